"""What passes through the pipeline: an `Utterance` going in, its `Reply` coming out.

Every utterance ends in `Replier.finish`, whichever stage answered it: the reply is handed
to speech, published on the bus (the face and the web follow it there) and given to
whoever asked (`babi say`, the voice input, the web page).
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

from babi.events import EventBus, ReplyReady

if TYPE_CHECKING:
    from babi.intents import Intent
    from babi.pipeline.speech import SpeechStage

BODY_NOT_CONNECTED = {"en": "My body is not connected.", "zh": "我的身体没有连接。"}
BUSY = "busy: too many requests are waiting; try again in a moment"


@dataclass(frozen=True, slots=True)
class Reply:
    """What BaBi answered one utterance; `t_*` are loop times for latency figures."""

    text: str
    intent: Literal["command", "chat"]
    command: str | None = None
    motion: str | None = None
    emotion: str | None = None
    language: str | None = None
    """The utterance's language, which the reply is in and spoken in."""
    spoken: bool = False
    interrupted: bool = False
    """A stop came after the utterance and before its answer: nothing was said or moved."""
    speech_dropped: bool = False
    """The answer was not spoken: the speech queue was full (more answers than BaBi can say)."""
    question: bool = False
    """The reply asks something: the next utterance is its answer (`babi.pipeline.followup`)."""
    t_received: float = 0.0
    t_intent: float = 0.0
    t_reply: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "reply": self.text,
            "intent": self.intent,
            "command": self.command,
            "motion": self.motion,
            "emotion": self.emotion,
            "language": self.language,
            "spoken": self.spoken,
            "interrupted": self.interrupted,
            "speech_dropped": self.speech_dropped,
            "question": self.question,
            "timings_ms": {
                "intent": round((self.t_intent - self.t_received) * 1000, 3),
                "reply": round((self.t_reply - self.t_received) * 1000, 3),
            },
        }


@dataclass(eq=False)
class Utterance:
    text: str
    source: str
    t_received: float
    reply: asyncio.Future[Reply] = field(repr=False)
    intent: Intent | None = None
    t_intent: float = 0.0


class Replier:
    """The pipeline's exit: speaks a reply, publishes it and resolves the utterance.

    It also remembers the last stop: an utterance received before it that is answered
    after it (a slow chat answer, a command that waited in the queue) is answered in
    text but neither spoken nor acted on, so a spoken "stop" is never undone by what was
    still pending.
    """

    def __init__(self, speech: SpeechStage, bus: EventBus) -> None:
        self.speech = speech
        self.bus = bus
        self.stopped_at = float("-inf")

    def stop(self) -> None:
        self.stopped_at = asyncio.get_running_loop().time()

    def overtaken(self, utterance: Utterance) -> bool:
        """A stop came after `utterance` was received."""
        return utterance.t_received < self.stopped_at

    def finish(
        self,
        utterance: Utterance,
        text: str,
        *,
        command: str | None = None,
        motion: str | None = None,
        emotion: str | None = None,
        interrupted: bool = False,
        question: bool = False,
    ) -> Reply:
        loop = asyncio.get_running_loop()
        language = utterance.intent.language if utterance.intent is not None else None
        spoken = False if interrupted else self.speech.say(text, language=language)
        dropped = bool(text) and not interrupted and not spoken
        reply = Reply(
            text=text,
            intent="command" if command else "chat",
            command=command,
            motion=None if interrupted else motion,
            emotion=None if interrupted else emotion,
            language=language,
            spoken=spoken,
            interrupted=interrupted,
            speech_dropped=dropped,
            question=question and not interrupted,
            t_received=utterance.t_received,
            t_intent=utterance.t_intent,
            t_reply=loop.time(),
        )
        self.bus.publish(
            ReplyReady(
                t=reply.t_reply,
                text=text,
                intent=reply.intent,
                command=command,
                motion=reply.motion,
                emotion=reply.emotion,
            )
        )
        if not utterance.reply.done():
            utterance.reply.set_result(reply)
        return reply
