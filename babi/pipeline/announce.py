"""Speaking first: what a skill uses to say something nobody asked for just now.

A reminder falls due at five, a timer rings, a question lapses: BaBi speaks, its face
shows the answer's emotion and moves its mouth, and the body plays an attention motion.
Requests end in `Replier.finish`; these have no request, so `Announcer.announce` does
the same three things itself (speech, a `ReplyReady` on the bus for the face and the
web page, a motion) and returns what it did.

The body moves only when that cannot surprise anyone: an attention motion plays when
the body is open, connected and idle; a closed body stays closed unless the skill asks
for ``open_body=True`` (config of the skill), because a box that unfolds itself on a
desk is a hazard as much as a feature. Whether the body is open is known from the
motions it finished (`BodyPosture`): the chip reports no joint angles.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from babi.errors import BabiError
from babi.events import EventBus, ReplyReady
from babi.form import BodyPosture
from babi.pipeline.intent import MotionPlayer
from babi.pipeline.speech import SpeechStage

log = logging.getLogger(__name__)

__all__ = ["ATTENTION_MOTION", "Announcement", "Announcer", "BodyPosture", "SkillHost"]

ATTENTION_MOTION = "attention"


@dataclass(frozen=True, slots=True)
class Announcement:
    text: str
    language: str | None
    spoken: bool
    motion: str | None
    emotion: str | None


class Announcer:
    def __init__(self, speech: SpeechStage, bus: EventBus, body: MotionPlayer, posture: BodyPosture) -> None:
        self.speech = speech
        self.bus = bus
        self.body = body
        self.posture = posture
        self.count = 0

    async def announce(
        self,
        text: str,
        *,
        language: str | None = None,
        emotion: str | None = "surprise",
        motion: str | None = ATTENTION_MOTION,
        open_body: bool = False,
    ) -> Announcement:
        """Say `text` in `language`'s voice, show `emotion`, and play `motion` if the body
        is open and idle (with `open_body`, a closed body opens first)."""
        played = await self._move(motion, open_body) if motion else None
        spoken = self.speech.say(text, language=language)
        self.count += 1
        self.bus.publish(
            ReplyReady(
                t=asyncio.get_running_loop().time(),
                text=text,
                intent="announcement",
                command=None,
                motion=played,
                emotion=emotion,
            )
        )
        log.info("announced %r (motion %s)", text, played)
        return Announcement(text, language, spoken, played, emotion)

    async def _move(self, motion: str, open_body: bool) -> str | None:
        body = self.body
        if not body.body_connected or body.busy:
            return None
        try:
            if not self.posture.is_open:
                if not open_body or self.posture.state != "closed":
                    return None
                await body.play_motion("open", preempt=False)
                await body.play_motion(motion, preempt=False)
                return f"open+{motion}"
            await body.play_motion(motion, preempt=False)
        except BabiError as exc:
            log.warning("announcement motion %s not played: %s", motion, exc)
            return None
        return motion


@dataclass(frozen=True)
class SkillHost:
    """What a skill's ``async start(host)`` gets: the way to act outside a request.

    - ``await host.announce(text, language="en", emotion="surprise", motion="attention",
      open_body=False)`` speaks, shows the face and (if the body is open) moves;
    - ``host.spawn(coro, name)`` runs a long-lived task that the daemon cancels at
      shutdown (an exception in it is logged, never fatal to the daemon);
    - ``host.state_dir`` is where the skill keeps what must survive a restart;
    - ``host.languages`` are the configured languages, the first the default;
    - ``host.body_open()`` tells whether the body is open.
    """

    announcer: Announcer
    state_dir: Path
    languages: tuple[str, ...]
    spawn: Callable[[Coroutine[Any, Any, Any], str], asyncio.Task[Any]]

    async def announce(self, text: str, **kwargs: Any) -> Announcement:
        return await self.announcer.announce(text, **kwargs)

    def body_open(self) -> bool:
        return self.announcer.posture.is_open
