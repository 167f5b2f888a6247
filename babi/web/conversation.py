"""The last utterances with their intent and reply, rebuilt from the bus for the control page.

The bus events of one utterance carry no shared id, but the stages keep order: the
intent stage handles utterances first in, first out, and so does the chat stage, while
commands are answered as soon as they are matched. So a reply belongs to the oldest
matched utterance still waiting for a reply of its kind.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

from babi.events import Event, IntentMatched, ReplyReady, UtteranceHeard

MAX_ENTRIES = 50


@dataclass(slots=True)
class Entry:
    id: int
    text: str
    source: str
    wall: float
    kind: str | None = None
    command: str | None = None
    reply: str | None = None
    motion: str | None = None
    emotion: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class Conversation:
    def __init__(self, maxlen: int = MAX_ENTRIES) -> None:
        self.entries: deque[Entry] = deque(maxlen=maxlen)
        self._unmatched: deque[Entry] = deque(maxlen=maxlen)
        self._waiting: dict[str, deque[Entry]] = {"command": deque(maxlen=maxlen), "chat": deque(maxlen=maxlen)}
        self._ids = itertools.count(1)

    def update(self, event: Event, wall: float) -> Entry | None:
        """The entry `event` changed, if it is one of an utterance's events."""
        if isinstance(event, UtteranceHeard):
            entry = Entry(id=next(self._ids), text=event.text, source=event.source, wall=wall)
            self.entries.append(entry)
            self._unmatched.append(entry)
            return entry
        if isinstance(event, IntentMatched) and self._unmatched:
            entry = self._unmatched.popleft()
            entry.kind = event.kind
            entry.command = event.command
            self._waiting.setdefault(event.kind, deque(maxlen=self._unmatched.maxlen)).append(entry)
            return entry
        if isinstance(event, ReplyReady):
            waiting = self._waiting.get(event.intent)
            if not waiting:
                return None
            entry = waiting.popleft()
            entry.reply = event.text
            entry.command = event.command or entry.command
            entry.motion = event.motion
            entry.emotion = event.emotion
            return entry
        return None

    def as_list(self) -> list[dict[str, Any]]:
        return [e.as_dict() for e in self.entries]
