"""`babi demo`, the README's first command: the daemon on the emulator answers "open"."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import babi


def _config(tmp_path: Path) -> Path:
    config = tmp_path / "config.toml"
    config.write_text('[web]\nport = 0\n[speech]\nengine = "null"\n')
    return config


def test_demo_opens_the_body_and_stops_the_daemon_cleanly(tmp_path: Path) -> None:
    result = babi("demo", "--config", str(_config(tmp_path)), env={"BABI_STATE_DIR": str(tmp_path)}, timeout=90)
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert "Hello, I am BaBi." in lines
    assert any(line.strip().startswith("motion open done: height 170 mm") for line in lines), result.stdout
    assert lines[-1] == "daemon stopped"


def test_demo_fails_when_the_daemon_cannot_start(tmp_path: Path) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text('[transport]\nkind = "pigeon"\n')
    result = babi("demo", "--config", str(broken), env={"BABI_STATE_DIR": str(tmp_path)}, timeout=90)
    assert result.returncode != 0
    assert "transport.kind" in result.stderr, result.stderr
