"""A remote voice with the local one behind it: BaBi never goes mute.

The chat fallback's rules (`babi.chat.fallback`): the remote speaker (a Wyoming TTS
service) gets its synthesis timeout; when it fails - down, slow, killed mid-utterance -
the local speaker (pyttsx3 by default) says the same text at once, one WARNING says so,
and the remote is not asked again for ``retry_s``; then the next utterance probes it, and
one line says when it is back. The face and the turn-taking see one speaker: only this
wrapper reports speaking started / finished.
"""

from __future__ import annotations

import asyncio
import logging

from babi.errors import SpeechError
from babi.speech.speaker import SpeakerBase, SpeechEventCallback

log = logging.getLogger(__name__)


class FallbackSpeaker(SpeakerBase):
    def __init__(
        self,
        primary: SpeakerBase,
        fallback: SpeakerBase,
        *,
        retry_s: float = 15.0,
        on_event: SpeechEventCallback | None = None,
    ) -> None:
        super().__init__(on_event=on_event)
        self.primary = primary
        self.fallback = fallback
        self.retry_s = retry_s
        self.name = f"{primary.name}+{fallback.name}"
        self.failing = False
        self.failures = 0
        self.fallbacks = 0
        self.last_error: str | None = None
        self._retry_at = 0.0
        self._started_primary = False

    async def start(self) -> None:
        await self.fallback.start()
        try:
            await self.primary.start()
            self._started_primary = True
        except SpeechError as exc:
            self._failed(exc)

    async def stop(self) -> None:
        await self.interrupt()
        try:
            await self.primary.stop()
        finally:
            await self.fallback.stop()

    def voice_for(self, language: str | None) -> str | None:
        """The language itself: each inner speaker picks its own voice for it."""
        return language

    async def _say(self, text: str, voice: str | None = None) -> None:
        language = voice  # see voice_for
        loop = asyncio.get_running_loop()
        if not self.failing or loop.time() >= self._retry_at:
            try:
                if not self._started_primary:
                    await self.primary.start()
                    self._started_primary = True
                await self.primary.speak(text, language=language)
            except SpeechError as exc:
                self._failed(exc)
            else:
                self._recovered()
                return
        self.fallbacks += 1
        await self.fallback.speak(text, language=language)

    async def _interrupt_engine(self) -> None:
        await asyncio.gather(self.primary.interrupt(), self.fallback.interrupt())

    def _failed(self, exc: SpeechError) -> None:
        self.failures += 1
        self.last_error = str(exc)
        self._retry_at = asyncio.get_running_loop().time() + self.retry_s
        if not self.failing:
            self.failing = True
            log.warning(
                "%s; the %s voice speaks until it is back (retry every %g s)", exc, self.fallback.name, self.retry_s
            )
        else:
            log.debug("still failing: %s", exc)

    def _recovered(self) -> None:
        if self.failing:
            log.warning(
                "speech engine %s is back after %d failure(s); %s spoke %d utterance(s)",
                self.primary.name,
                self.failures,
                self.fallback.name,
                self.fallbacks,
            )
            self.failing = False
            self.failures = 0
