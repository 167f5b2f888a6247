"""Follow-up turns: a skill asks, and the next utterance is its answer.

Some things must not happen on one sentence: "send an email to Mom saying I'm late" is
answered with a question ("Send 'I'm late' to Mom?"), and nothing is sent until the
next utterance says yes. A skill returns a `FollowUp` instead of a text: its `question`
is the reply now, and the next utterance that is not a stop goes to `on_answer` before
commands and skills see it (OVOS calls this "converse"). `on_answer` returns the reply,
another `FollowUp` (ask again), or None: "not an answer to me", and the utterance is then
handled as if nothing had been asked.

A question lapses after `timeout_s` (then `on_timeout` may say something), on "cancel"
in either language (then `cancelled` is the reply), and on a stop. Only one question is
open at a time: a new one replaces the old.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Union

from babi.intents import normalize_text

if TYPE_CHECKING:
    from babi.intents import Intent

log = logging.getLogger(__name__)

CANCEL_WORDS: dict[str, tuple[str, ...]] = {
    "en": ("cancel", "cancel it", "never mind", "nevermind", "forget it"),
    "zh": ("取消", "算了", "不用了"),
}
CANCELLED: dict[str, str] = {"en": "Okay, cancelled.", "zh": "好的,已取消。"}

SkillAnswer = Union[str, "FollowUp", None]
"""What a skill (or an answer handler) gives back: a reply, a question, or "not mine"."""


@dataclass(frozen=True, slots=True)
class FollowUp:
    """A question whose answer is the next utterance."""

    question: str
    on_answer: Callable[[str, Intent], Awaitable[SkillAnswer]]
    timeout_s: float = 20.0
    on_timeout: Callable[[], Awaitable[str | None]] | None = None
    """Called when nobody answered in time; a text it returns is announced."""
    cancelled: Mapping[str, str] = field(default_factory=lambda: dict(CANCELLED))
    """The reply to "cancel", per language."""
    emotion: str | None = None


def is_cancel(text: str, language: str) -> bool:
    """`text` is a cancel word of `language` (or of any language: "取消" is never chat)."""
    normalized = normalize_text(text)
    words = [*CANCEL_WORDS.get(language, ()), *(w for ws in CANCEL_WORDS.values() for w in ws)]
    return normalized in {normalize_text(w) for w in words}


@dataclass(slots=True)
class PendingQuestion:
    followup: FollowUp
    language: str
    deadline: float


class FollowUps:
    """The one open question, its deadline, and what happens when it lapses."""

    def __init__(self, *, on_timeout_text: Callable[[str, str], object] | None = None) -> None:
        self._pending: PendingQuestion | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._timeouts: set[asyncio.Task[None]] = set()
        self.on_timeout_text = on_timeout_text
        """``(text, language)``: speaks what a lapsed question's `on_timeout` returned."""
        self.asked = 0
        self.lapsed = 0

    @property
    def pending(self) -> PendingQuestion | None:
        return self._pending

    def ask(self, followup: FollowUp, language: str) -> None:
        if followup.timeout_s <= 0:
            raise ValueError(f"a follow-up needs a positive timeout, got {followup.timeout_s!r}")
        self.cancel()
        loop = asyncio.get_running_loop()
        self._pending = PendingQuestion(followup, language, loop.time() + followup.timeout_s)
        self._timer = loop.call_at(self._pending.deadline, self._lapse)
        self.asked += 1

    def take(self) -> PendingQuestion | None:
        """The open question, which the caller now answers; it is no longer open."""
        pending, self._pending = self._pending, None
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if pending is not None and asyncio.get_running_loop().time() >= pending.deadline:
            self._expired(pending)
            return None
        return pending

    def cancel(self) -> None:
        """Drop the open question without asking its skill (a stop, a new question)."""
        self._pending = None
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    async def close(self) -> None:
        self.cancel()
        for task in list(self._timeouts):
            task.cancel()
        if self._timeouts:
            await asyncio.wait(self._timeouts)

    def _lapse(self) -> None:
        pending, self._pending, self._timer = self._pending, None, None
        if pending is not None:
            self._expired(pending)

    def _expired(self, pending: PendingQuestion) -> None:
        self.lapsed += 1
        if pending.followup.on_timeout is None:
            return
        task = asyncio.create_task(self._run_timeout(pending), name="babi-followup-timeout")
        self._timeouts.add(task)
        task.add_done_callback(self._timeouts.discard)

    async def _run_timeout(self, pending: PendingQuestion) -> None:
        assert pending.followup.on_timeout is not None
        try:
            text = await pending.followup.on_timeout()
        except asyncio.CancelledError:
            raise
        except Exception:
            log.exception("a follow-up's on_timeout failed")
            return
        if text and self.on_timeout_text is not None:
            self.on_timeout_text(text, pending.language)

    def status(self) -> dict[str, object]:
        pending = self._pending
        return {
            "open": pending.followup.question if pending else None,
            "asked": self.asked,
            "lapsed": self.lapsed,
        }
