"""The chat stage: what is not a command is answered by a skill or the chat backend.

Skills (plugins: time, jokes, ...) get the first word; the backend (with its built-in
fallback, `babi.chat.fallback`) answers the rest. The answer's emotion is read from its
words and, where the face is set up to, that emotion's designed motion plays while the
body is idle. Answers are produced in order, one at a time, so the conversation history
stays the conversation.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Sequence
from typing import Protocol

from babi.chat.backend import ChatBackend, ChatHistory
from babi.errors import BabiError, MotionError
from babi.intents import Intent
from babi.pipeline.followup import FollowUp, FollowUps, SkillAnswer
from babi.pipeline.intent import MotionPlayer
from babi.pipeline.utterance import Replier, Utterance

log = logging.getLogger(__name__)


class Skill(Protocol):
    """Answers some chat before the chat backend does (time, jokes, ...); None: not mine.

    `handle` may also return a `FollowUp`: its question is the reply, and the next
    utterance is its answer (`babi.pipeline.followup`). Optional members, looked up by
    name: ``claims(text, intent) -> bool`` takes an utterance that contains a command
    phrase ("remind me to close the window") away from the command list (never a stop);
    ``async start(host: SkillHost)`` / ``async stop()`` give a skill that acts on its own
    (due reminders) a lifecycle and a way to speak (`babi.pipeline.announce`);
    ``status() -> dict`` shows in `babi status`.
    """

    name: str

    async def handle(self, text: str, intent: Intent) -> SkillAnswer: ...


class Emotions(Protocol):
    """What the chat stage needs of the face: an answer's emotion, and the motion it plays."""

    def tag(self, text: str) -> str | None: ...

    def motion_for(self, emotion: str) -> str | None: ...


class NoEmotions:
    """The face is off: answers carry no emotion."""

    def tag(self, text: str) -> str | None:
        return None

    def motion_for(self, emotion: str) -> str | None:
        return None


class ChatStage:
    def __init__(
        self,
        backend: ChatBackend,
        replier: Replier,
        body: MotionPlayer,
        *,
        skills: Sequence[Skill] = (),
        emotions: Emotions | None = None,
        history_turns: int = 6,
        maxsize: int = 32,
        followups: FollowUps | None = None,
    ) -> None:
        self.backend = backend
        self.replier = replier
        self.body = body
        self.skills = list(skills)
        self.emotions: Emotions = emotions or NoEmotions()
        self.history = ChatHistory(max_turns=history_turns)
        self.followups = followups or FollowUps()
        self.queue: asyncio.Queue[Utterance] = asyncio.Queue(maxsize=maxsize)

    async def submit(self, utterance: Utterance) -> None:
        """Wait for room: requests are refused at the pipeline's entry, not half way."""
        await self.queue.put(utterance)

    def claimed(self, text: str, intent: Intent) -> bool:
        """A skill claims `text`, so a command phrase inside it is not an order."""
        for skill in self.skills:
            claims = getattr(skill, "claims", None)
            if claims is None:
                continue
            try:
                if claims(text, intent):
                    return True
            except Exception:
                log.exception("skill %s failed to tell whether it claims %r", getattr(skill, "name", skill), text)
        return False

    async def answer(self, utterance: Utterance) -> str | FollowUp:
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
                answer = await self.answer(utterance)
            except asyncio.CancelledError:
                raise
            except Exception as exc:
                log.exception("chat failed on %r", utterance.text)
                if not utterance.reply.done():
                    utterance.reply.set_exception(BabiError(f"chat failed: {exc}"))
                continue
            if isinstance(answer, FollowUp):
                await self.reply_question(utterance, answer)
                continue
            self.history.add(utterance.text, answer)
            await self._reply(utterance, answer)

    async def reply_question(self, utterance: Utterance, followup: FollowUp) -> None:
        """Ask `followup`'s question as the reply; the next utterance is its answer."""
        assert utterance.intent is not None
        if self.replier.overtaken(utterance):
            self.replier.finish(utterance, followup.question, interrupted=True)
            return
        self.followups.ask(followup, utterance.intent.language)
        emotion = followup.emotion or self.emotions.tag(followup.question)
        self.replier.finish(utterance, followup.question, emotion=emotion, question=True)

    async def _reply(self, utterance: Utterance, text: str) -> None:
        if self.replier.overtaken(utterance):
            self.replier.finish(utterance, text, interrupted=True)
            return
        emotion = self.emotions.tag(text)
        motion = self.emotions.motion_for(emotion) if emotion else None
        if motion is not None and not self.body.is_open():
            # it swings out of the open end stops and back: from closed it would half open the body
            log.info("emotion motion %s skipped: the body is not open", motion)
            motion = None
        if motion is not None and self.body.body_connected and not self.body.busy:
            try:
                await self.body.play_motion(motion)
            except MotionError as exc:
                log.warning("emotion motion %s not played: %s", motion, exc)
                motion = None
        else:
            motion = None
        self.replier.finish(utterance, text, motion=motion, emotion=emotion)
