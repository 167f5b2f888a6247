"""The seam between the daemon and whatever answers chat: a `ChatBackend`.

The daemon keeps the conversation (`ChatHistory`) and hands the recent turns to the
backend on each request, so a backend holds no per-user state and can be swapped, wrapped
in a fallback or restarted without losing the thread of the talk.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable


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
