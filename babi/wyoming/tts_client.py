"""A remote Wyoming text-to-speech service as one of babi's speakers.

`WyomingSpeaker` sends ``synthesize`` and collects ``audio-start``, the chunks and
``audio-stop`` into a WAV, which babi's own player plays (so "stop" cuts it at once, as
with pyttsx3's player output). Only synthesis is under ``timeout_s``; playing takes as long
as the audio. Every failure is a `SpeechError` naming the service, which
`babi.speech.fallback` answers with the local voice.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import logging
import tempfile
import wave
from pathlib import Path

from wyoming.audio import AudioChunk, AudioStart, AudioStop
from wyoming.error import Error
from wyoming.tts import Synthesize, SynthesizeVoice

from babi.errors import ServiceError, SpeechError
from babi.speech.player import AudioPlayer, play_wav
from babi.speech.speaker import SpeakerBase, SpeechEventCallback
from babi.wyoming.asr_client import _client, describe

log = logging.getLogger(__name__)

MAX_AUDIO_S = 120.0


class WyomingSpeaker(SpeakerBase):
    """Config ``[speech] engine = "wyoming"``, ``uri``, ``voice``, ``timeout_s``."""

    name = "wyoming"

    def __init__(
        self,
        uri: str,
        player: AudioPlayer,
        *,
        voice: str | None = None,
        timeout_s: float = 3.0,
        keep_time: bool = True,
        on_event: SpeechEventCallback | None = None,
    ) -> None:
        super().__init__(on_event=on_event)
        self.uri = uri
        self.player = player
        self.voice = voice or None
        self.timeout_s = timeout_s
        self.keep_time = keep_time
        self.program: str | None = None
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._count = 0

    async def start(self) -> None:
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="babi-wyoming-tts-")
        try:
            info = await describe(self.uri, self.timeout_s)
        except ServiceError as exc:
            raise SpeechError(str(exc)) from None
        if not info.tts:
            raise SpeechError(f"Wyoming service {self.uri} offers no speech synthesis")
        self.program = info.tts[0].name

    async def stop(self) -> None:
        await super().stop()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    async def synthesize(self, text: str, *, voice: str | None = None) -> bytes:
        """`text` as WAV bytes from the service, in `voice` (else the configured one);
        `SpeechError` on any failure."""
        client = _client(self.uri, self.timeout_s)
        name = voice or self.voice
        wanted = SynthesizeVoice(name=name) if name else None
        fmt: AudioStart | None = None
        pcm = bytearray()
        try:
            async with asyncio.timeout(self.timeout_s):
                await client.connect()
                await client.write_event(Synthesize(text=text, voice=wanted).event())
                while True:
                    event = await client.read_event()
                    if event is None:
                        raise SpeechError(f"Wyoming TTS {self.uri} closed the connection mid-utterance")
                    if Error.is_type(event.type):
                        raise SpeechError(f"Wyoming TTS {self.uri} said: {Error.from_event(event).text}")
                    if AudioStart.is_type(event.type):
                        fmt = AudioStart.from_event(event)
                    elif AudioChunk.is_type(event.type) and fmt is not None:
                        pcm += AudioChunk.from_event(event).audio
                        if len(pcm) > MAX_AUDIO_S * fmt.rate * fmt.width * fmt.channels:
                            raise SpeechError(f"Wyoming TTS {self.uri} sent more than {MAX_AUDIO_S:g} s of audio")
                    elif AudioStop.is_type(event.type):
                        if fmt is None:
                            raise SpeechError(f"Wyoming TTS {self.uri} stopped audio it never started")
                        return _wav(fmt, bytes(pcm))
        except TimeoutError:
            raise SpeechError(f"Wyoming TTS {self.uri}: no complete audio within {self.timeout_s:g} s") from None
        except (OSError, ServiceError) as exc:
            raise SpeechError(f"Wyoming TTS {self.uri} unreachable: {exc}") from None
        finally:
            with contextlib.suppress(Exception):
                await client.disconnect()

    async def _say(self, text: str, voice: str | None = None) -> None:
        if self._tmp is None:
            raise SpeechError("WyomingSpeaker.speak() before start()")
        data = await self.synthesize(text, voice=voice)
        self._count += 1
        path = Path(self._tmp.name) / f"utterance-{self._count:05d}.wav"
        path.write_bytes(data)
        try:
            await play_wav(self.player, path, keep_time=self.keep_time)
        finally:
            path.unlink(missing_ok=True)

    async def _interrupt_engine(self) -> None:
        await self.player.stop()


def _wav(fmt: AudioStart, pcm: bytes) -> bytes:
    out = io.BytesIO()
    with wave.open(out, "wb") as w:
        w.setframerate(fmt.rate)
        w.setsampwidth(fmt.width)
        w.setnchannels(fmt.channels)
        w.writeframes(pcm)
    return out.getvalue()
