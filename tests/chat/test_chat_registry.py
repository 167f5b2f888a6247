"""Backends by name; plugins extend the registry; config errors name the key."""

from __future__ import annotations

import pytest

from babi.chat import BACKENDS, BuiltinResponder, ChatConfig, FallbackChat, create_backend, register_backend
from babi.config import parse_config
from babi.errors import ConfigError


class Echo:
    name = "echo"

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix

    async def reply(self, text, history=()):
        return self.prefix + text

    async def aclose(self):
        return None


@pytest.fixture
def clean_registry():
    saved = dict(BACKENDS)
    yield
    BACKENDS.clear()
    BACKENDS.update(saved)


def test_builtin_is_default_and_not_wrapped():
    assert isinstance(create_backend(ChatConfig()), BuiltinResponder)


def test_unknown_backend_names_known_ones():
    with pytest.raises(ConfigError, match=r"'telepathy'.*builtin, ollama, openai"):
        create_backend(ChatConfig(backend="telepathy"))


async def test_plugin_backend_is_created_and_wrapped(clean_registry):
    register_backend("echo", lambda config, client: Echo(str(config.extra["prefix"])))
    config = parse_config('[chat]\nbackend = "echo"\n[chat.extra]\nprefix = "> "\n').chat
    chat = create_backend(config)
    assert isinstance(chat, FallbackChat)
    assert await chat.reply("hi") == "> hi"
    plain = parse_config('[chat]\nbackend = "echo"\nfallback = false\n[chat.extra]\nprefix = ""\n').chat
    assert isinstance(create_backend(plain), Echo)


def test_register_twice_needs_replace(clean_registry):
    with pytest.raises(ConfigError, match="already registered"):
        register_backend("openai", lambda c, cl: Echo(""))
    register_backend("openai", lambda c, cl: Echo(""), replace=True)
    assert isinstance(
        create_backend(ChatConfig(backend="openai", base_url="http://127.0.0.1:9", model="m", fallback=False)), Echo
    )


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('timeout_s = "slow"', "chat.timeout_s: must be a number"),
        ('fallback = "yes"', "chat.fallback: must be true or false"),
        ("history_turns = 2.5", "chat.history_turns: must be a whole number"),
        ("retry_s = -1", "chat.retry_s: must be >= 0"),
        ("backend = 3", "chat.backend: must be a string"),
        ('backend = "ollama"\ntimout_s = 2', r"chat.timout_s: unknown key"),
    ],
)
def test_config_errors_name_key_and_file(table, message):
    with pytest.raises(ConfigError, match=message) as info:
        parse_config(f"[chat]\n{table}\n", source="babi.toml")
    assert "babi.toml:" in str(info.value)
