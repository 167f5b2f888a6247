"""`babi serve tts`: babi's voice as a Wyoming text-to-speech service.

The voice is espeak-ng, the engine under babi's pyttsx3 and wavfile speakers on Linux,
run as a cancellable subprocess (``babi.speech.espeak``). ``synthesize`` picks a voice by
name, else by language, else the server's default (``speech.voice``), and answers with
``audio-start``, chunks of about 60 ms, ``audio-stop``; a bad request gets an ``error``
event and the connection stays usable.
"""

from __future__ import annotations

import asyncio
import io
import logging
import wave

from wyoming.audio import AudioChunk, AudioStart, AudioStop
from wyoming.error import Error
from wyoming.event import Event
from wyoming.info import Describe, Info
from wyoming.server import AsyncEventHandler
from wyoming.tts import Synthesize

from babi.errors import BabiError
from babi.speech.espeak import espeak_wav
from babi.wyoming.describe import EspeakVoice

log = logging.getLogger(__name__)

MAX_TEXT = 4000
CHUNK_MS = 60


class TtsService:
    def __init__(
        self, info: Info, voices: list[EspeakVoice], *, default_voice: str = "en", rate_wpm: int = 170
    ) -> None:
        self.info = info
        self.voices = {v.name: v for v in voices}
        self.default_voice = default_voice
        self.rate_wpm = rate_wpm
        self.requests = 0

    def voice_for(self, name: str | None, language: str | None) -> str:
        if name:
            if self.voices and name not in self.voices:
                raise BabiError(f"no espeak-ng voice {name!r} (describe lists {len(self.voices)})")
            return name
        if language:
            lang = language.lower().replace("_", "-")
            for candidate in (lang, lang.split("-")[0]):
                if candidate in self.voices:
                    return candidate
            raise BabiError(f"no espeak-ng voice for language {language!r}")
        return self.default_voice


class TtsHandler(AsyncEventHandler):
    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, *, service: TtsService) -> None:
        super().__init__(reader, writer)
        self.service = service

    async def handle_event(self, event: Event) -> bool:
        if Describe.is_type(event.type):
            await self.write_event(self.service.info.event())
            return True
        if not Synthesize.is_type(event.type):
            return True
        try:
            request = Synthesize.from_event(event)
            text = request.text.strip()
            if not text:
                raise BabiError("synthesize: the text is empty")
            if len(text) > MAX_TEXT:
                raise BabiError(f"synthesize: the text is too long ({len(text)} characters, at most {MAX_TEXT})")
            voice = request.voice
            name = self.service.voice_for(voice.name if voice else None, voice.language if voice else None)
            data = await espeak_wav(text, voice=name, rate_wpm=self.service.rate_wpm)
        except BabiError as exc:
            log.warning("tts request failed: %s", exc)
            await self.write_event(Error(text=str(exc), code="babi-tts").event())
            return True
        self.service.requests += 1
        await self._send_audio(data)
        return True

    async def _send_audio(self, data: bytes) -> None:
        with wave.open(io.BytesIO(data), "rb") as w:
            rate, width, channels = w.getframerate(), w.getsampwidth(), w.getnchannels()
            pcm = w.readframes(w.getnframes())
        await self.write_event(AudioStart(rate=rate, width=width, channels=channels).event())
        step = max(1, rate * CHUNK_MS // 1000) * width * channels
        for offset in range(0, len(pcm), step):
            chunk = AudioChunk(rate=rate, width=width, channels=channels, audio=pcm[offset : offset + step])
            await self.write_event(chunk.event())
        await self.write_event(AudioStop().event())
