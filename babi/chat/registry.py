"""Chat backends by name, so config picks one and plugins add their own."""

from __future__ import annotations

from collections.abc import Callable

import httpx

from babi.chat.backend import ChatBackend
from babi.chat.builtin import BuiltinResponder
from babi.chat.fallback import FallbackChat
from babi.chat.ollama import OllamaChat
from babi.chat.openai import OpenAIChat
from babi.config import ChatConfig
from babi.errors import ConfigError

BackendFactory = Callable[[ChatConfig, "httpx.AsyncClient | None"], ChatBackend]
"""``factory(config, client)``: build a backend from the ``[chat]`` table; `client` is the
daemon's shared httpx client (None: make your own and close it in ``aclose``)."""


def _http_kwargs(config: ChatConfig, client: httpx.AsyncClient | None) -> dict[str, object]:
    return {
        "client": client,
        "timeout_s": config.timeout_s,
        "persona": config.persona,
        "history_turns": config.history_turns,
        "max_tokens": config.max_tokens,
        "temperature": config.temperature,
        "max_reply_bytes": config.max_reply_kb * 1024,
    }


def _openai(config: ChatConfig, client: httpx.AsyncClient | None) -> ChatBackend:
    return OpenAIChat(config.base_url, config.model, api_key_env=config.api_key_env, **_http_kwargs(config, client))


def _ollama(config: ChatConfig, client: httpx.AsyncClient | None) -> ChatBackend:
    return OllamaChat(config.base_url, config.model, **_http_kwargs(config, client))  # type: ignore[arg-type]


def _builtin(config: ChatConfig, client: httpx.AsyncClient | None) -> ChatBackend:
    return BuiltinResponder()


BACKENDS: dict[str, BackendFactory] = {
    "builtin": _builtin,
    "openai": _openai,
    "ollama": _ollama,
}


def register_backend(name: str, factory: BackendFactory, *, replace: bool = False) -> None:
    """Make `name` usable as ``chat.backend``; a plugin replacing a built-in must say so."""
    if not name or not isinstance(name, str):
        raise ConfigError(f"chat backend name must be a non-empty string, got {name!r}")
    if name in BACKENDS and not replace:
        raise ConfigError(f"chat backend {name!r} is already registered (pass replace=True to override)")
    BACKENDS[name] = factory


def create_backend(config: ChatConfig, client: httpx.AsyncClient | None = None) -> ChatBackend:
    """The backend `config.backend` names, wrapped in `FallbackChat` unless it is the
    built-in one or ``chat.fallback`` is false."""
    factory = BACKENDS.get(config.backend)
    if factory is None:
        known = ", ".join(sorted(BACKENDS))
        raise ConfigError(f"chat.backend {config.backend!r} is not a known chat backend (known: {known})")
    backend = factory(config, client)
    if isinstance(backend, BuiltinResponder) or not config.fallback:
        return backend
    return FallbackChat(backend, BuiltinResponder(), timeout_s=config.timeout_s, retry_s=config.retry_s)
