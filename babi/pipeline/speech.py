"""The speech stage: replies are spoken one after another, and `interrupt` cuts them."""

from __future__ import annotations

import asyncio
import contextlib
import logging

from babi.events import EventBus, SpeakingFinished, SpeakingStarted
from babi.speech.speaker import Speaker

log = logging.getLogger(__name__)


class SpeechStage:
    """Speaks queued texts in order on one task; the queue is bounded, a full one refuses."""

    def __init__(self, speaker: Speaker, bus: EventBus, *, maxsize: int = 16) -> None:
        self.speaker = speaker
        self.bus = bus
        self.queue: asyncio.Queue[tuple[str, str | None]] = asyncio.Queue(maxsize=maxsize)
        self.speaking: str | None = None
        self._current: asyncio.Task[None] | None = None

    def say(self, text: str, *, language: str | None = None) -> bool:
        """Queue `text`, to be spoken with `language`'s voice; False when there is nothing
        to say or no room."""
        if not text:
            return False
        try:
            self.queue.put_nowait((text, language))
        except asyncio.QueueFull:
            log.warning("speech queue full; not speaking %r", text)
            return False
        return True

    async def interrupt(self) -> None:
        """Drop what is queued and cut what is being said; returns when it is quiet."""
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
            text, language = await self.queue.get()
            self.speaking = text
            self.bus.publish(SpeakingStarted(t=loop.time(), text=text))
            self._current = current = asyncio.create_task(
                self.speaker.speak(text, language=language), name="babi-speak"
            )
            interrupted = False
            try:
                await asyncio.wait({current})
                if current.cancelled():
                    interrupted = True
                elif current.exception() is not None:
                    log.warning("speech failed: %s", current.exception())
            finally:
                if not current.done():
                    current.cancel()
                self.speaking = None
                self._current = None
                self.bus.publish(SpeakingFinished(t=loop.time(), text=text, interrupted=interrupted))
