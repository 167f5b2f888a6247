"""Every broken config of the corpus is refused before anything runs: keyed ones with
``FILE:LINE: KEY``, whole-file ones naming the file in one line."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from babi.config import load_config
from babi.daemon import Daemon
from babi.errors import ConfigError
from tests.support.broken_configs import KEYED, WHOLE_FILE, write


async def refusal(path: Path, tmp_path: Path) -> str:
    """The error `babi run` would stop with (its config loaded, then its daemon started)."""
    try:
        config = load_config(path)
        daemon = Daemon(config, socket=tmp_path / "s.sock")
        try:
            await daemon.start()
        finally:
            await daemon.close()
    except ConfigError as exc:
        return str(exc)
    raise AssertionError(f"{path.name} started")


@pytest.mark.parametrize(("name", "text", "key"), KEYED, ids=[c[0] for c in KEYED])
async def test_a_broken_setting_is_refused_with_file_line_and_key(tmp_path: Path, name: str, text: str, key: str):
    path = write(tmp_path, name, text)
    message = await refusal(path, tmp_path)
    assert re.match(rf"{re.escape(str(path))}:\d+: {re.escape(key)}: \S", message), message
    assert "\n" not in message


@pytest.mark.parametrize(("name", "data"), WHOLE_FILE, ids=[c[0] for c in WHOLE_FILE])
async def test_a_file_that_is_no_config_is_refused_in_one_line(tmp_path: Path, name: str, data: bytes) -> None:
    path = write(tmp_path, name, data)
    message = await refusal(path, tmp_path)
    assert message.startswith(f"{path}") and "\n" not in message and len(message) < 400, message


def test_the_corpus_is_large_enough() -> None:
    assert len(KEYED) + len(WHOLE_FILE) >= 50
