"""The typed event bus that stages and observers (face, logs, tests) share, and every event.

Events are small frozen dataclasses, all defined here so one file lists what can be seen on
the bus: an utterance heard, its intent, the reply, speaking, the face, motion, the link. Publishing never blocks and never fails because of an
observer: a slow subscriber's bounded queue drops its oldest event (and counts the drop),
a raising callback is logged and kept.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from babi.protocol import MotorCode

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Event:
    """Base of all bus events; `t` is the loop time at which it happened."""

    t: float


# --- motion -------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class MotionStarted(Event):
    motion: str
    run_id: int


@dataclass(frozen=True, slots=True)
class CodeSent(Event):
    code: MotorCode
    motion: str | None
    run_id: int | None
    scheduled: float | None = None
    """The deadline the code was meant for (loop time); None for keepalives and stops."""
    keepalive: bool = False


@dataclass(frozen=True, slots=True)
class MotionFinished(Event):
    motion: str
    run_id: int


@dataclass(frozen=True, slots=True)
class MotionAborted(Event):
    motion: str
    run_id: int
    reason: str


# --- link ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class LinkStateChanged(Event):
    transport: str
    state: str
    """One of ``connecting``, ``connected``, ``lost``, ``closed``."""
    detail: str = ""


@dataclass(frozen=True, slots=True)
class ChipNotification(Event):
    transport: str
    data: bytes


# --- dialogue -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class UtteranceHeard(Event):
    text: str
    source: str
    """Where it came from: ``socket``, ``voice``, ``web``, ..."""


@dataclass(frozen=True, slots=True)
class IntentMatched(Event):
    text: str
    kind: str
    """``command`` or ``chat``."""
    command: str | None


@dataclass(frozen=True, slots=True)
class ReplyReady(Event):
    text: str
    intent: str
    command: str | None
    motion: str | None
    emotion: str | None = None


@dataclass(frozen=True, slots=True)
class SpeakingStarted(Event):
    text: str


@dataclass(frozen=True, slots=True)
class SpeakingFinished(Event):
    text: str
    interrupted: bool = False


@dataclass(frozen=True, slots=True)
class WakeWordDetected(Event):
    name: str
    engine: str
    """"micro" (in-process) or "wyoming"."""


@dataclass(frozen=True, slots=True)
class FaceChanged(Event):
    emotion: str
    speaking: bool


E = TypeVar("E", bound=Event)


@dataclass
class _Subscription:
    types: tuple[type[Event], ...]
    queue: asyncio.Queue[Event] | None = None
    callback: Callable[[Event], Any] | None = None
    dropped: int = 0


@dataclass
class EventBus:
    """Fan-out of events to subscribers; publishing is synchronous and cheap."""

    _subs: list[_Subscription] = field(default_factory=list)

    def publish(self, event: Event) -> None:
        for sub in list(self._subs):
            if not isinstance(event, sub.types):
                continue
            if sub.callback is not None:
                try:
                    sub.callback(event)
                except Exception:
                    log.exception("event observer %r failed on %r", sub.callback, event)
            elif sub.queue is not None:
                if sub.queue.full():
                    sub.queue.get_nowait()
                    sub.dropped += 1
                sub.queue.put_nowait(event)

    def add_listener(self, callback: Callable[[E], Any], *types: type[E]) -> Callable[[], None]:
        """Call `callback(event)` for each event of `types` (all if none); returns an unsubscribe."""
        sub = _Subscription(types=types or (Event,), callback=callback)  # type: ignore[arg-type]
        self._subs.append(sub)

        def unsubscribe() -> None:
            if sub in self._subs:
                self._subs.remove(sub)

        return unsubscribe

    async def subscribe(self, *types: type[E], maxsize: int = 1000) -> AsyncIterator[E]:
        """Iterate over events of `types` as they come; the subscription ends with the loop."""
        queue: asyncio.Queue[Event] = asyncio.Queue(maxsize=maxsize)
        sub = _Subscription(types=types or (Event,), queue=queue)
        self._subs.append(sub)
        try:
            while True:
                yield await queue.get()  # type: ignore[misc]
        finally:
            self._subs.remove(sub)
