"""`babi serve asr`: babi's vosk recognizer as a Wyoming speech-to-text service.

One connection, one recognizer (the model is loaded once per process and shared). A
``transcribe`` may carry ``transcript_terms``: a babi client sends its command phrases
there, and they become the grammar, so a second BaBi hears its own commands; without
them the server's own command list is the grammar. Audio in any rate, width and channel
count is converted to 16 kHz mono 16-bit.

Streaming: every audio chunk is answered by one ``transcript-chunk`` holding the running
text, between ``transcript-start`` and ``transcript-stop``; then ``transcript`` has the
final text, and its ``context`` says which recognizer gave it (grammar or free) - what a
babi client needs to commit a command early, as the local recognizer does.
"""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path
from typing import Any

from wyoming.asr import Transcribe, Transcript, TranscriptChunk, TranscriptStart, TranscriptStop
from wyoming.audio import AudioChunk, AudioChunkConverter, AudioStart, AudioStop
from wyoming.error import Error
from wyoming.event import Event
from wyoming.info import Describe, Info
from wyoming.server import AsyncEventHandler

from babi.config import AsrConfig
from babi.errors import BabiError
from babi.intents import normalize_text
from babi.voice.asr import Recognizer
from babi.voice.capture.source import SAMPLE_RATE

log = logging.getLogger(__name__)

MAX_TERMS = 500
MAX_TERM_CHARS = 100
MAX_UTTERANCE_S = 60.0


class AsrService:
    """What every connection shares: the config, the default phrases and the describe answer."""

    def __init__(self, config: AsrConfig, phrases: list[str], info: Info, *, streaming: bool = True) -> None:
        self.config = config
        self.phrases = phrases
        self.info = info
        self.streaming = streaming
        self.connections = 0
        self.utterances = 0


class AsrHandler(AsyncEventHandler):
    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, *, service: AsrService) -> None:
        super().__init__(reader, writer)
        self.service = service
        self._phrases = service.phrases
        self._language: str | None = None
        self._recognizer: Recognizer | None = None
        self._recognizer_phrases: list[str] | None = None
        self._converter = AudioChunkConverter(rate=SAMPLE_RATE, width=2, channels=1)
        self._open = False
        self._audio_s = 0.0
        service.connections += 1

    async def handle_event(self, event: Event) -> bool:
        try:
            return await self._handle(event)
        except BabiError as exc:
            log.warning("asr request failed: %s", exc)
            await self.write_event(Error(text=str(exc), code="babi-asr").event())
            await self._close_recognizer()
            return True

    async def _handle(self, event: Event) -> bool:
        if Describe.is_type(event.type):
            await self.write_event(self.service.info.event())
        elif Transcribe.is_type(event.type):
            request = Transcribe.from_event(event)
            self._language = request.language
            self._phrases = _terms(request.transcript_terms) or self.service.phrases
        elif AudioStart.is_type(event.type):
            recognizer = await self._recognizer_for(self._phrases)
            await recognizer.begin()
            self._open = True
            self._audio_s = 0.0
            if self.service.streaming:
                await self.write_event(TranscriptStart(language=self._language).event())
        elif AudioChunk.is_type(event.type):
            if not self._open or self._recognizer is None:
                raise BabiError("audio-chunk before audio-start")
            chunk = self._converter.convert(AudioChunk.from_event(event))
            self._audio_s += len(chunk.audio) / (2 * SAMPLE_RATE)
            if self._audio_s > MAX_UTTERANCE_S:
                self._open = False
                await self._recognizer.reset()
                raise BabiError(f"utterance longer than {MAX_UTTERANCE_S:g} s; dropped")
            partial = await self._recognizer.accept(chunk.audio)
            if self.service.streaming:
                await self.write_event(TranscriptChunk(text=partial).event())
        elif AudioStop.is_type(event.type):
            if not self._open or self._recognizer is None:
                raise BabiError("audio-stop before audio-start")
            self._open = False
            hyp = await self._recognizer.finish()
            self.service.utterances += 1
            if self.service.streaming:
                await self.write_event(TranscriptStop().event())
            context: dict[str, Any] = {
                "babi": {"mode": hyp.mode.value, "grammar_text": hyp.grammar_text, "free_text": hyp.free_text}
            }
            await self.write_event(Transcript(text=hyp.text, language=self._language, context=context).event())
            log.debug("transcribed %.2f s of audio: %r", self._audio_s, hyp.text)
        return True

    async def _recognizer_for(self, phrases: list[str]) -> Recognizer:
        if self._recognizer is not None and self._recognizer_phrases == phrases:
            return self._recognizer
        await self._close_recognizer()
        recognizer = Recognizer(self.service.config, phrases)
        await recognizer.__aenter__()
        self._recognizer, self._recognizer_phrases = recognizer, phrases
        return recognizer

    async def _close_recognizer(self) -> None:
        recognizer, self._recognizer, self._open = self._recognizer, None, False
        if recognizer is not None:
            await recognizer.__aexit__(None, None, None)

    async def disconnect(self) -> None:
        await self._close_recognizer()


def _terms(terms: list[str] | None) -> list[str]:
    """A client's phrases as a grammar: bounded, normalized, each at most one line."""
    if not terms:
        return []
    if len(terms) > MAX_TERMS:
        raise BabiError(f"transcript_terms: at most {MAX_TERMS} phrases, got {len(terms)}")
    phrases = []
    for term in terms:
        if not isinstance(term, str) or len(term) > MAX_TERM_CHARS:
            raise BabiError(f"transcript_terms: each phrase must be text of at most {MAX_TERM_CHARS} characters")
        phrase = normalize_text(term)
        if phrase:
            phrases.append(phrase)
    return list(dict.fromkeys(phrases))


def model_for(config: AsrConfig) -> Path:
    from babi.voice.model import resolve_model_path

    return resolve_model_path(config.model_path, config.lang)
