"""The config loader: strict, typed, errors that name key, file and line; config.toml = defaults."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from babi.config import Config, load_config, parse_config, socket_path
from babi.errors import ConfigError

REPO = Path(__file__).resolve().parent.parent


def comparable(config: Config) -> dict:
    return config.model_dump()


def test_the_documented_config_file_is_exactly_the_defaults() -> None:
    assert comparable(load_config(REPO / "config.toml")) == comparable(Config())


def test_every_default_key_is_documented_in_config_toml() -> None:
    text = (REPO / "config.toml").read_text()
    for section in (
        "daemon",
        "transport",
        "transport.serial",
        "transport.ble",
        "transport.link",
        "emulator",
        "motion",
        "chat",
        "speech",
        "audio",
        "face",
    ):
        assert f"[{section}]" in text
    config = Config()
    for section in ("daemon", "emulator", "motion", "speech", "audio", "face"):
        for name in type(getattr(config, section)).model_fields:
            if name not in ("lexicon",):
                assert f"\n{name} = " in text, f"{section}.{name} is not documented in config.toml"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[daemon]\nlangauge = "en"\n', r"x.toml:2: daemon.langauge: unknown key"),
        ('[daemon]\nlanguages = ["fr"]\n', r"x.toml:2: daemon.languages.0: must be one of 'en', 'zh', got 'fr'"),
        ("[daemon]\nlanguages = []\n", r"x.toml:2: daemon.languages"),
        ('[daemon]\nlanguages = ["en", "en"]\n', r"x.toml:2: daemon.languages: lists a language twice"),
        ('\n\n[transport.serial]\nbaudrate = "fast"\n', r"x.toml:4: transport.serial.baudrate: must be a whole number"),
        ("[motion]\nkeepalive_s = -1\n", r"x.toml:2: motion.keepalive_s: must be >= 0"),
        ('[motion]\nfiles = "a.toml"\n', r"motion.files: must be a list"),
        ("[chat]\ntimeout_s = 0\n", r"x.toml:2: chat.timeout_s: must be > 0"),
        ('[chat]\napi_key_env = "sk-live-123 456"\n', r"chat.api_key_env: must be the NAME of an environment variable"),
        ("[transport]\nkind = 'usb'\n", r"transport.kind: must be one of"),
        ("nonsense = 1\n", r"x.toml:1: nonsense: unknown key"),
        ("[commands.wave]\nphrases = 3\n", r"x.toml:2: commands.wave.phrases: must be a table"),
        ("[face]\nenabled = 1\n", r"face.enabled: must be true or false"),
        ("[daemon\n", r"x.toml: not valid TOML"),
    ],
)
def test_bad_config_names_key_file_and_line(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_config(text, source="x.toml")


def test_api_key_never_in_config_and_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "missing.toml")
    config = parse_config('[chat]\napi_key_env = "MY_KEY"\n')
    assert config.chat.api_key_env == "MY_KEY"


def test_socket_path_precedence(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("BABI_SOCKET", raising=False)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.delenv("RUNTIME_DIRECTORY", raising=False)
    assert socket_path(Config()) == tmp_path / "babi" / "babi.sock"
    monkeypatch.setenv("RUNTIME_DIRECTORY", "/run/babi")
    assert socket_path(Config()) == Path("/run/babi/babi.sock")
    config = parse_config('[daemon]\nsocket = "s.sock"\n', base_dir=tmp_path)
    assert socket_path(config) == tmp_path / "s.sock"
    monkeypatch.setenv("BABI_SOCKET", "/x/env.sock")
    assert socket_path(config) == Path("/x/env.sock")
    assert socket_path(config, "/x/flag.sock") == Path("/x/flag.sock")
    assert os.environ["BABI_SOCKET"] == "/x/env.sock"
