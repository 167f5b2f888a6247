"""The dialogue pipeline: utterance -> intent -> command | chat -> reply and speech (thesis 4.2).

Stages are objects with one job each, joined by bounded queues so a flood of requests is
refused as busy instead of growing without end:

    inputs --[utterances]--> IntentStage --command--> motion scheduler + SpeechStage
                                          \\--chat--[chats]--> ChatStage --> SpeechStage

`stop` never waits in a queue: the intent stage acts on it as soon as it is read, and it
aborts the motion and cuts the speech.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from babi.chat.backend import ChatBackend, ChatHistory
from babi.errors import BabiError, MotionError
from babi.events import Event, EventBus
from babi.intents import Intent, IntentMatcher
from babi.motions import MotionLibrary
from babi.speech.speaker import Speaker

log = logging.getLogger(__name__)

BODY_NOT_CONNECTED = {"en": "My body is not connected.", "zh": "我的身体没有连接。"}
BUSY = "busy: too many requests are waiting; try again in a moment"


class BusyError(BabiError):
    """A stage's queue is full."""


# --- events -----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class UtteranceHeard(Event):
    text: str
    source: str


@dataclass(frozen=True, slots=True)
class IntentMatched(Event):
    text: str
    kind: str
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


# --- data -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Reply:
    """What BaBi answered one utterance; `t_*` are loop times for latency figures."""

    text: str
    intent: Literal["command", "chat"]
    command: str | None = None
    motion: str | None = None
    emotion: str | None = None
    spoken: bool = False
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


class Skill(Protocol):
    """Answers some chat before the chat backend does (time, jokes, ...); None: not mine."""

    name: str

    async def handle(self, text: str, intent: Intent) -> str | None: ...


class MotionPlayer(Protocol):
    """What the intent stage needs of the body: the scheduler, behind the link state."""

    @property
    def body_connected(self) -> bool: ...

    @property
    def busy(self) -> bool:
        """A motion is playing or waiting."""
        ...

    async def play_motion(self, name: str) -> None: ...

    async def stop_motion(self) -> None: ...


# --- stages -----------------------------------------------------------------------------


class SpeechStage:
    """Speaks replies one after another; `interrupt` cuts the current one and the queue."""

    def __init__(self, speaker: Speaker, bus: EventBus, *, maxsize: int = 16) -> None:
        self.speaker = speaker
        self.bus = bus
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=maxsize)
        self.speaking: str | None = None
        self._current: asyncio.Task[None] | None = None

    def say(self, text: str) -> bool:
        if not text:
            return False
        try:
            self.queue.put_nowait(text)
        except asyncio.QueueFull:
            log.warning("speech queue full; not speaking %r", text)
            return False
        return True

    async def interrupt(self) -> None:
        while not self.queue.empty():
            self.queue.get_nowait()
        current = self._current
        if current is not None and not current.done():
            current.cancel()
            with contextlib.suppress(Exception):
                await self.speaker.interrupt()
            await asyncio.wait({current})

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            text = await self.queue.get()
            self.speaking = text
            self.bus.publish(SpeakingStarted(t=loop.time(), text=text))
            self._current = asyncio.create_task(self.speaker.speak(text), name="babi-speak")
            interrupted = False
            try:
                await asyncio.wait({self._current})
                if self._current.cancelled():
                    interrupted = True
                elif self._current.exception() is not None:
                    log.warning("speech failed: %s", self._current.exception())
            finally:
                self.speaking = None
                self._current = None
                self.bus.publish(SpeakingFinished(t=loop.time(), text=text, interrupted=interrupted))


class ChatStage:
    """Answers chat in order: skills first, then the chat backend (with its own fallback)."""

    def __init__(
        self,
        backend: ChatBackend,
        *,
        skills: Sequence[Skill] = (),
        history_turns: int = 6,
        on_reply: Callable[[Utterance, str], Awaitable[None]],
        maxsize: int = 32,
    ) -> None:
        self.backend = backend
        self.skills = list(skills)
        self.history = ChatHistory(max_turns=history_turns)
        self.on_reply = on_reply
        self.queue: asyncio.Queue[Utterance] = asyncio.Queue(maxsize=maxsize)

    async def submit(self, utterance: Utterance) -> None:
        """Wait for room: requests are refused at the pipeline's entry, not half way."""
        await self.queue.put(utterance)

    async def answer(self, utterance: Utterance) -> str:
        assert utterance.intent is not None
        for skill in self.skills:
            try:
                answer = await skill.handle(utterance.text, utterance.intent)
            except asyncio.CancelledError:
                raise
            except Exception:
                log.exception("skill %s failed on %r; skipping it", getattr(skill, "name", skill), utterance.text)
                continue
            if answer:
                return answer
        return await self.backend.reply(utterance.text, list(self.history))

    async def run(self) -> None:
        while True:
            utterance = await self.queue.get()
            if utterance.reply.done():
                continue  # the requester gave up
            try:
                text = await self.answer(utterance)
            except asyncio.CancelledError:
                raise
            except Exception as exc:
                log.exception("chat failed on %r", utterance.text)
                if not utterance.reply.done():
                    utterance.reply.set_exception(BabiError(f"chat failed: {exc}"))
                continue
            self.history.add(utterance.text, text)
            await self.on_reply(utterance, text)


class IntentStage:
    """Decides what each utterance is and acts on commands at once."""

    def __init__(
        self,
        matcher: IntentMatcher,
        motions: MotionLibrary,
        body: MotionPlayer,
        speech: SpeechStage,
        chat: ChatStage,
        bus: EventBus,
        *,
        language: str = "en",
        maxsize: int = 64,
        tag_emotion: Callable[[str], str | None] = lambda text: None,
        emotion_motion: Callable[[str], str | None] = lambda emotion: None,
    ) -> None:
        self.matcher = matcher
        self.motions = motions
        self.body = body
        self.speech = speech
        self.chat = chat
        self.bus = bus
        self.language = language
        self.queue: asyncio.Queue[Utterance] = asyncio.Queue(maxsize=maxsize)
        self.tag_emotion = tag_emotion
        self.emotion_motion = emotion_motion

    def submit(self, text: str, *, source: str) -> Utterance:
        loop = asyncio.get_running_loop()
        utterance = Utterance(text=text, source=source, t_received=loop.time(), reply=loop.create_future())
        try:
            self.queue.put_nowait(utterance)
        except asyncio.QueueFull:
            raise BusyError(BUSY) from None
        self.bus.publish(UtteranceHeard(t=utterance.t_received, text=text, source=source))
        return utterance

    async def run(self) -> None:
        while True:
            utterance = await self.queue.get()
            try:
                await self.handle(utterance)
            except asyncio.CancelledError:
                raise
            except Exception as exc:
                if not isinstance(exc, BabiError):
                    log.exception("handling %r failed", utterance.text)
                if not utterance.reply.done():
                    utterance.reply.set_exception(exc if isinstance(exc, BabiError) else BabiError(str(exc)))

    async def handle(self, utterance: Utterance) -> None:
        loop = asyncio.get_running_loop()
        intent = self.matcher.match(utterance.text)
        utterance.intent = intent
        utterance.t_intent = loop.time()
        command = intent.command
        self.bus.publish(
            IntentMatched(
                t=utterance.t_intent, text=intent.text, kind=intent.kind, command=command.name if command else None
            )
        )
        if command is None:
            await self.chat.submit(utterance)
            return
        if command.stop:
            await asyncio.gather(self.body.stop_motion(), self.speech.interrupt())
            self.finish(utterance, command.reply(self.language) or "", command=command.name)
            return
        motion = command.motion
        if motion is not None:
            self.motions[motion]  # unknown motion: error before anything moves
            if not self.body.body_connected:
                self.finish(
                    utterance, BODY_NOT_CONNECTED.get(self.language, BODY_NOT_CONNECTED["en"]), command=command.name
                )
                return
            try:
                await self.body.play_motion(motion)
            except MotionError as exc:
                self.finish(utterance, str(exc), command=command.name)
                return
        self.finish(utterance, command.reply(self.language) or "", command=command.name, motion=motion)

    async def answer_chat(self, utterance: Utterance, text: str) -> None:
        """A chat answer: its emotion sets the face and, if the body is idle, plays a motion."""
        emotion = self.tag_emotion(text)
        motion = self.emotion_motion(emotion) if emotion else None
        if motion is not None and self.body.body_connected and not self.body.busy:
            try:
                await self.body.play_motion(motion)
            except MotionError as exc:
                log.warning("emotion motion %s not played: %s", motion, exc)
                motion = None
        else:
            motion = None
        self.finish(utterance, text, motion=motion, emotion=emotion)

    def finish(
        self,
        utterance: Utterance,
        text: str,
        *,
        command: str | None = None,
        motion: str | None = None,
        speak: bool = True,
        emotion: str | None = None,
    ) -> None:
        loop = asyncio.get_running_loop()
        spoken = self.speech.say(text) if speak else False
        reply = Reply(
            text=text,
            intent="command" if command else "chat",
            command=command,
            motion=motion,
            emotion=emotion,
            spoken=spoken,
            t_received=utterance.t_received,
            t_intent=utterance.t_intent,
            t_reply=loop.time(),
        )
        self.bus.publish(
            ReplyReady(t=reply.t_reply, text=text, intent=reply.intent, command=command, motion=motion, emotion=emotion)
        )
        if not utterance.reply.done():
            utterance.reply.set_result(reply)
