"""The seam between the daemon and whatever answers chat: a `ChatBackend`.

The daemon keeps the conversation (`ChatHistory`) and hands the recent turns to the
backend on each request, so a backend holds no per-user state and can be swapped, wrapped
in a fallback or restarted without losing the thread of the talk.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from babi.errors import ConfigError

PERSONA = (
    "You are BaBi, a small friendly robot that unfolds from a phone-sized box, rolls on "
    "wheels, sings and dances. You talk with children and families. Be warm, curious and "
    "kind, never scary or rude. Answer in one or two short sentences of plain speech, "
    "with no lists, markdown or emoji, because your answer is spoken aloud."
)


@dataclass(frozen=True, slots=True)
class Turn:
    """One exchange: what the person said and what BaBi answered."""

    user: str
    robot: str


class ChatHistory:
    """The last `max_turns` exchanges (config ``chat.history_turns``), oldest first."""

    def __init__(self, max_turns: int = 6) -> None:
        self._turns: deque[Turn] = deque(maxlen=max(0, max_turns))

    def add(self, user: str, robot: str) -> None:
        self._turns.append(Turn(user, robot))

    def clear(self) -> None:
        self._turns.clear()

    def __iter__(self) -> Iterator[Turn]:
        return iter(self._turns)

    def __len__(self) -> int:
        return len(self._turns)


@runtime_checkable
class ChatBackend(Protocol):
    """Answers one utterance; raises `babi.errors.ChatError` when it cannot."""

    name: str

    async def reply(self, text: str, history: Sequence[Turn] = ()) -> str: ...

    async def aclose(self) -> None: ...


@dataclass(slots=True)
class ChatConfig:
    """The ``[chat]`` config table; each field's key is ``chat.<field>``."""

    backend: str = "builtin"
    """``chat.backend``: "builtin", "openai", "ollama" or a plugin's backend name."""
    base_url: str = ""
    """``chat.base_url``: server root, e.g. ``http://127.0.0.1:11434`` (no ``/v1`` or ``/api``)."""
    model: str = ""
    """``chat.model``: model name the server knows, e.g. ``llama3.2:1b`` or ``gpt-4o-mini``."""
    api_key_env: str | None = None
    """``chat.api_key_env``: NAME of the environment variable holding the Bearer key."""
    timeout_s: float = 4.0
    """``chat.timeout_s``: per-request deadline; after it the built-in responder answers."""
    history_turns: int = 6
    """``chat.history_turns``: how many past exchanges are sent with each request."""
    persona: str = PERSONA
    """``chat.persona``: the system prompt."""
    max_tokens: int = 120
    """``chat.max_tokens``: answer length cap sent to the server."""
    temperature: float = 0.7
    """``chat.temperature``."""
    retry_s: float = 15.0
    """``chat.retry_s``: after a failure, the built-in answers at once for this long before the
    backend is tried again (so a dead or slow server does not make every answer slow)."""
    fallback: bool = True
    """``chat.fallback``: wrap a network backend in `FallbackChat` with the built-in responder."""
    extra: dict[str, object] = field(default_factory=dict)
    """Other ``chat.*`` keys, for plugin backends (an error for the built-in ones)."""

    def __post_init__(self) -> None:
        for key in ("timeout_s", "retry_s"):
            if getattr(self, key) < 0:
                raise ConfigError(f"chat.{key} must not be negative, got {getattr(self, key)!r}")


def trim_history(history: Sequence[Turn], max_turns: int) -> Sequence[Turn]:
    if max_turns <= 0:
        return ()
    return list(history)[-max_turns:]


def chat_messages(persona: str, history: Sequence[Turn], text: str, max_turns: int) -> list[dict[str, str]]:
    """The OpenAI/Ollama message list: system persona, recent turns, the new utterance."""
    messages = [{"role": "system", "content": persona}]
    for turn in trim_history(history, max_turns):
        messages.append({"role": "user", "content": turn.user})
        messages.append({"role": "assistant", "content": turn.robot})
    messages.append({"role": "user", "content": text})
    return messages
