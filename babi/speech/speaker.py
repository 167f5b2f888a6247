"""The `Speaker` seam: say a text aloud, return when done or interrupted.

Every speaker serialises its utterances (one voice), can be interrupted at any moment
(the stop word, barge-in) and reports ``speaking_started`` / ``speaking_finished`` to
an optional callback, which the daemon forwards to its bus so the face moves its mouth
exactly while the voice is heard. An interrupt also drops utterances still waiting
their turn, so "stop" silences the robot rather than only its current sentence.
"""

from __future__ import annotations

import asyncio
import logging
import re
from collections.abc import Awaitable, Callable
from typing import ClassVar, Literal, Protocol, runtime_checkable

from babi.history import History

log = logging.getLogger(__name__)

HISTORY = 1000
"""Utterances a speaker remembers (`NullSpeaker.spoken`, `WavFileSpeaker.utterances`)."""

SpeechEventKind = Literal["speaking_started", "speaking_finished"]
SpeechEventCallback = Callable[[SpeechEventKind, str], object]
"""``on_event(kind, text)``; called on the event loop, must not block."""

_CJK = re.compile(r"[\u3400-\u4dbf\u4e00-\u9fff\u3040-\u30ff\uac00-\ud7af]")


@runtime_checkable
class Speaker(Protocol):
    name: str

    async def start(self) -> None:
        """Acquire the engine; raises `babi.errors.SpeechError` if it cannot run."""

    async def stop(self) -> None:
        """Interrupt what is being said and release the engine."""

    async def speak(self, text: str, *, language: str | None = None) -> None:
        """Say `text` in `language`'s voice (None: the configured voice); returns when it
        has been said or was interrupted."""

    async def interrupt(self) -> None:
        """Stop the current utterance and drop the waiting ones."""


def estimate_duration(text: str, wpm: float = 170.0, cjk_per_s: float = 4.5) -> float:
    """How long speaking `text` takes: words at `wpm`, Chinese/Japanese/Korean by character."""
    cjk = len(_CJK.findall(text))
    words = len(_CJK.sub(" ", text).split())
    return words * 60.0 / wpm + cjk / cjk_per_s


class SpeakerBase:
    """Serialisation, interruption and events shared by the speakers; subclasses give `_say`."""

    name = "speaker"
    default_voices: ClassVar[dict[str, str]] = {}
    """The engine's own voice per language, where it is not the configured one."""

    def __init__(self, *, on_event: SpeechEventCallback | None = None) -> None:
        self.on_event = on_event
        self.voices: dict[str, str] = {}
        """Config ``speech.voices``: the voice per language; wins over `default_voices`."""
        self._lock = asyncio.Lock()
        self._generation = 0
        self._interrupted = asyncio.Event()
        self.speaking: str | None = None
        """The text being spoken now, None when silent."""

    async def start(self) -> None:
        return None

    async def stop(self) -> None:
        await self.interrupt()

    async def __aenter__(self) -> SpeakerBase:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    def voice_for(self, language: str | None) -> str | None:
        """The voice for `language`; None: the engine's configured voice."""
        if language is None:
            return None
        return self.voices.get(language) or self.default_voices.get(language)

    async def speak(self, text: str, *, language: str | None = None) -> None:
        text = text.strip()
        if not text:
            return
        voice = self.voice_for(language)
        generation = self._generation
        async with self._lock:
            if generation != self._generation:
                return
            self._interrupted.clear()
            self.speaking = text
            self._emit("speaking_started", text)
            try:
                await self._until_interrupted(self._say(text, voice))
            finally:
                self.speaking = None
                self._emit("speaking_finished", text)

    async def interrupt(self) -> None:
        self._generation += 1
        self._interrupted.set()
        if self.speaking is not None:
            await self._interrupt_engine()

    async def _say(self, text: str, voice: str | None = None) -> None:
        """Say `text`, in `voice` when given (else the engine's configured voice)."""
        raise NotImplementedError

    async def _interrupt_engine(self) -> None:
        """Engine-specific part of an interrupt (the `_say` task is cancelled anyway)."""

    async def _until_interrupted(self, work: Awaitable[None]) -> None:
        task = asyncio.ensure_future(work)
        waiter = asyncio.ensure_future(self._interrupted.wait())
        try:
            await asyncio.wait({task, waiter}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            waiter.cancel()
            if not task.done():
                task.cancel()
                await asyncio.wait({task})
        if not task.cancelled():
            task.result()

    def _emit(self, kind: SpeechEventKind, text: str) -> None:
        if self.on_event is None:
            return
        try:
            self.on_event(kind, text)
        except Exception:
            log.exception("speech event callback failed on %s", kind)


class NullSpeaker(SpeakerBase):
    """No voice: logs what would be said (config ``speech.engine = "null"``).

    With ``realtime=True`` it takes as long as saying the text would (`estimate_duration`),
    so the face and the turn-taking behave as with a voice; else it returns at once.
    `spoken` keeps the last `HISTORY` texts, for headless runs and tests.
    """

    name = "null"

    def __init__(
        self, *, realtime: bool = True, wpm: float = 170.0, on_event: SpeechEventCallback | None = None
    ) -> None:
        super().__init__(on_event=on_event)
        self.realtime = realtime
        self.wpm = wpm
        self.spoken: History[str] = History(maxlen=HISTORY)
        self.voices_used: History[str | None] = History(maxlen=HISTORY)

    async def _say(self, text: str, voice: str | None = None) -> None:
        log.info("say%s: %s", f" ({voice})" if voice else "", text)
        self.spoken.append(text)
        self.voices_used.append(voice)
        if self.realtime:
            await asyncio.sleep(estimate_duration(text, self.wpm))
