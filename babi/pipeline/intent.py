"""The intent stage, the pipeline's entry: is an utterance a command or chat? (thesis 4.2)

Every input (the control socket, the voice input, the web page) calls `IntentStage.submit`.
The text is matched there and then, so a stop is acted on before `submit` returns to its
caller's loop turn: it never waits behind a chat answer, queued speech or a queued motion.
Everything else waits in a bounded queue (a full one refuses the request as busy) and is
handled in order: a command plays its motion and gets its prepared reply, chat goes on to
the chat stage.
"""

from __future__ import annotations

import asyncio
import logging
from typing import TYPE_CHECKING, Protocol

from babi.errors import BabiError, BusyError, MotionError
from babi.events import EventBus, IntentMatched, UtteranceHeard
from babi.intents import Command, Intent
from babi.motions import MotionLibrary
from babi.pipeline.followup import CANCELLED, FollowUp, PendingQuestion, is_cancel
from babi.pipeline.speech import SpeechStage
from babi.pipeline.utterance import BODY_NOT_CONNECTED, BUSY, Replier, Utterance

if TYPE_CHECKING:
    from babi.pipeline.chat import ChatStage

log = logging.getLogger(__name__)


class Matcher(Protocol):
    """What the intent stage needs of matching: `babi.intents.IntentMatcher` for one
    language, `babi.languages.MultilingualMatcher` for several."""

    commands: list[Command]

    def match(self, text: str) -> Intent: ...


class MotionPlayer(Protocol):
    """What the pipeline needs of the body: the scheduler, behind the link state."""

    @property
    def body_connected(self) -> bool: ...

    @property
    def busy(self) -> bool:
        """A motion is playing or waiting."""
        ...

    async def play_motion(self, name: str, *, preempt: bool | None = None) -> object:
        """Play `name`; `preempt` True aborts what plays, False queues behind it, None: config."""
        ...

    async def stop_motion(self) -> None: ...

    def is_open(self) -> bool:
        """In the open form (designed motions start from the open end stops)."""
        ...


class IntentStage:
    def __init__(
        self,
        matcher: Matcher,
        motions: MotionLibrary,
        body: MotionPlayer,
        speech: SpeechStage,
        chat: ChatStage,
        replier: Replier,
        bus: EventBus,
        *,
        maxsize: int = 64,
        answer_timeout_s: float = 30.0,
    ) -> None:
        self.matcher = matcher
        self.motions = motions
        self.body = body
        self.speech = speech
        self.chat = chat
        self.replier = replier
        self.bus = bus
        self.answer_timeout_s = answer_timeout_s
        self.queue: asyncio.Queue[Utterance] = asyncio.Queue(maxsize=maxsize)
        self._stopping: set[asyncio.Task[None]] = set()

    def submit(self, text: str, *, source: str, intent: Intent | None = None) -> Utterance:
        """Take an utterance in; its `reply` future resolves with the answer.

        `intent`: already decided (the voice front end weighs what it heard against the
        same commands, and its chat must stay chat even when the free text looks like
        a command); else matched here."""
        loop = asyncio.get_running_loop()
        utterance = Utterance(text=text, source=source, t_received=loop.time(), reply=loop.create_future())
        if intent is None:
            intent = self.matcher.match(text)
            if intent.command is not None and not intent.command.stop and self.chat.claimed(text, intent):
                intent = Intent("chat", intent.text, language=intent.language)
        utterance.intent = intent
        utterance.t_intent = loop.time()
        if intent.command is not None and intent.command.stop:
            self.bus.publish(UtteranceHeard(t=utterance.t_received, text=text, source=source))
            self._publish_intent(utterance)
            task = asyncio.create_task(self._stop(utterance), name="babi-stop")
            self._stopping.add(task)
            task.add_done_callback(self._stopping.discard)
            return utterance
        try:
            self.queue.put_nowait(utterance)
        except asyncio.QueueFull:
            raise BusyError(BUSY) from None
        self.bus.publish(UtteranceHeard(t=utterance.t_received, text=text, source=source))
        return utterance

    async def stop(self) -> None:
        """Motors to ``00000+`` and speech cut at once; what was pending is not acted on,
        and an open question is dropped."""
        self.replier.stop()
        self.chat.followups.cancel()
        await asyncio.gather(self.body.stop_motion(), self.speech.interrupt())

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
        intent = utterance.intent
        assert intent is not None
        self._publish_intent(utterance)
        pending = self.chat.followups.take()
        if pending is not None and await self._answer(utterance, pending):
            return
        command = intent.command
        if command is None:
            await self.chat.submit(utterance)
            return
        language = intent.language
        reply = command.reply(language) or ""
        if self.replier.overtaken(utterance):
            self.replier.finish(utterance, reply, command=command.name, interrupted=True)
            return
        motion = command.motion
        if motion is not None:
            self.motions[motion]  # unknown motion: error before anything moves
            if not self.body.body_connected:
                text = BODY_NOT_CONNECTED.get(language, BODY_NOT_CONNECTED["en"])
                self.replier.finish(utterance, text, command=command.name)
                return
            try:
                await self.body.play_motion(motion, preempt=command.preempt)
            except MotionError as exc:
                self.replier.finish(utterance, str(exc), command=command.name)
                return
        self.replier.finish(utterance, reply, command=command.name, motion=motion)

    async def _answer(self, utterance: Utterance, pending: PendingQuestion) -> bool:
        """Give `utterance` to the open question; False: it was no answer to it."""
        intent = utterance.intent
        assert intent is not None
        followup = pending.followup
        if is_cancel(utterance.text, intent.language):
            text = followup.cancelled.get(intent.language) or CANCELLED.get(intent.language) or CANCELLED["en"]
            self.replier.finish(utterance, text)
            return True
        try:
            async with asyncio.timeout(self.answer_timeout_s):
                result = await followup.on_answer(utterance.text, intent)
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            log.exception("the answer to %r failed", followup.question)
            raise BabiError(f"the answer to {followup.question!r} failed: {exc}") from exc
        if result is None:
            return False
        if isinstance(result, FollowUp):
            await self.chat.reply_question(utterance, result)
        else:
            self.replier.finish(utterance, result, emotion=self.chat.emotions.tag(result))
        return True

    async def _stop(self, utterance: Utterance) -> None:
        assert utterance.intent is not None and utterance.intent.command is not None
        try:
            await self.stop()
        except Exception as exc:
            log.exception("stop failed")
            if not utterance.reply.done():
                utterance.reply.set_exception(BabiError(f"stop failed: {exc}"))
            return
        command = utterance.intent.command
        self.replier.finish(utterance, command.reply(utterance.intent.language) or "", command=command.name)

    def _publish_intent(self, utterance: Utterance) -> None:
        intent = utterance.intent
        assert intent is not None
        self.bus.publish(
            IntentMatched(
                t=utterance.t_intent,
                text=intent.text,
                kind=intent.kind,
                command=intent.command.name if intent.command else None,
            )
        )
