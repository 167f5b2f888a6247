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
from babi.pipeline.intent import MotionPlayer
from babi.pipeline.utterance import Replier, Utterance

log = logging.getLogger(__name__)


class Skill(Protocol):
    """Answers some chat before the chat backend does (time, jokes, ...); None: not mine."""

    name: str

    async def handle(self, text: str, intent: Intent) -> str | None: ...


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
    ) -> None:
        self.backend = backend
        self.replier = replier
        self.body = body
        self.skills = list(skills)
        self.emotions: Emotions = emotions or NoEmotions()
        self.history = ChatHistory(max_turns=history_turns)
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
            await self._reply(utterance, text)

    async def _reply(self, utterance: Utterance, text: str) -> None:
        if self.replier.overtaken(utterance):
            self.replier.finish(utterance, text, interrupted=True)
            return
        emotion = self.emotions.tag(text)
        motion = self.emotions.motion_for(emotion) if emotion else None
        if motion is not None and self.body.body_connected and not self.body.busy:
            try:
                await self.body.play_motion(motion)
            except MotionError as exc:
                log.warning("emotion motion %s not played: %s", motion, exc)
                motion = None
        else:
            motion = None
        self.replier.finish(utterance, text, motion=motion, emotion=emotion)
