"""`babi serve asr`: babi's vosk recognizer as a Wyoming speech-to-text service.

A ``transcribe`` may carry ``transcript_terms``: a babi client sends its grammar there
(its command sentences and sink), and its decision settings in the context, so a second
BaBi hears its own commands exactly as its local recognizer would; without them the
server's own command list is the grammar. Recognizers are pooled per grammar, since a
client opens one connection per utterance and building a recognizer for a grammar of a
few thousand sentences costs more than the utterance's first frames may wait (the model
is loaded once per process). Audio in any rate, width and channel count is converted to
16 kHz mono 16-bit.

Streaming: every audio chunk is answered by one ``transcript-chunk`` holding the running
text, between ``transcript-start`` and ``transcript-stop``; then ``transcript`` has the
final text, and its ``context`` says which recognizer gave it (grammar or free). A babi
client also gets the grammar readings (``babi-readings``) before the free recognizer is
finished, and may send the cleaned audio beside each chunk (``babi-audio-cleaned``); see
`babi.wyoming.describe`.
"""

from __future__ import annotations

import asyncio
import logging
from collections import OrderedDict
from dataclasses import dataclass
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
from babi.voice.asr import Hypothesis, Recognizer
from babi.voice.capture.source import SAMPLE_RATE
from babi.wyoming.describe import CLEANED_AUDIO, READINGS

log = logging.getLogger(__name__)

MAX_TERMS = 20_000
MAX_TERM_CHARS = 200
MAX_UTTERANCE_S = 60.0
MAX_ALTERNATIVES = 100
"""As `[voice.decision] alternatives` allows."""
POOLED_GRAMMARS = 4
"""Grammars whose idle recognizers are kept (least recently used dropped first)."""
IDLE_PER_GRAMMAR = 2
MAX_ACTIVE = 8
"""Utterances decoded at once; more get a ``busy`` error (each holds three decoders)."""


@dataclass(frozen=True, slots=True)
class _Kind:
    phrases: tuple[str, ...]
    alternatives: int
    cleaned_grammar: bool


class AsrService:
    """What every connection shares: the config, the default phrases and the describe answer."""

    def __init__(self, config: AsrConfig, phrases: list[str], info: Info, *, streaming: bool = True) -> None:
        self.config = config
        self.phrases = phrases
        self.info = info
        self.streaming = streaming
        self.connections = 0
        self.utterances = 0
        self.built = 0
        """Recognizers built (the rest of the utterances reused a pooled one)."""
        self.active = 0
        self._idle: OrderedDict[_Kind, list[Recognizer]] = OrderedDict()

    async def take(self, kind: _Kind) -> Recognizer:
        """An idle recognizer for `kind`, or a new one; `BabiError` when `MAX_ACTIVE`
        are in use."""
        if self.active >= MAX_ACTIVE:
            raise BabiError(f"busy: {MAX_ACTIVE} utterances are being recognized; try again")
        idle = self._idle.get(kind)
        self.active += 1
        if idle:
            self._idle.move_to_end(kind)
            return idle.pop()
        recognizer = Recognizer(
            self.config, list(kind.phrases), alternatives=kind.alternatives, cleaned_grammar=kind.cleaned_grammar
        )
        try:
            await recognizer.__aenter__()
        except BaseException:
            self.active -= 1
            raise
        self.built += 1
        return recognizer

    async def give_back(self, kind: _Kind, recognizer: Recognizer) -> None:
        self.active -= 1
        idle = self._idle.setdefault(kind, [])
        self._idle.move_to_end(kind)
        if len(idle) >= IDLE_PER_GRAMMAR:
            await recognizer.__aexit__(None, None, None)
        else:
            idle.append(recognizer)
        while len(self._idle) > POOLED_GRAMMARS:
            _, dropped = self._idle.popitem(last=False)
            for old in dropped:
                await old.__aexit__(None, None, None)

    async def close(self) -> None:
        while self._idle:
            _, dropped = self._idle.popitem()
            for old in dropped:
                await old.__aexit__(None, None, None)


class AsrHandler(AsyncEventHandler):
    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, *, service: AsrService) -> None:
        super().__init__(reader, writer)
        self.service = service
        self._kind = _Kind(tuple(service.phrases), 0, False)
        self._readings = False
        self._language: str | None = None
        self._recognizer: Recognizer | None = None
        self._recognizer_kind: _Kind | None = None
        self._converter = AudioChunkConverter(rate=SAMPLE_RATE, width=2, channels=1)
        self._cleaned: bytes | None = None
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
            babi = (request.context or {}).get("babi")
            self._readings = isinstance(babi, dict)
            alternatives, cleaned = _settings(babi) if isinstance(babi, dict) else (0, False)
            phrases = _terms(request.transcript_terms) or self.service.phrases
            self._kind = _Kind(tuple(phrases), alternatives, cleaned)
        elif AudioStart.is_type(event.type):
            recognizer = await self._recognizer_for(self._kind)
            await recognizer.begin()
            self._cleaned = None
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
            cleaned_pcm, self._cleaned = self._cleaned, None
            if cleaned_pcm is not None and len(cleaned_pcm) != len(chunk.audio):
                raise BabiError(f"{CLEANED_AUDIO}: {len(cleaned_pcm)} bytes for an audio-chunk of {len(chunk.audio)}")
            partial = await self._recognizer.accept(chunk.audio, cleaned_pcm)
            if self.service.streaming:
                await self.write_event(TranscriptChunk(text=partial).event())
        elif AudioStop.is_type(event.type):
            if not self._open or self._recognizer is None:
                raise BabiError("audio-stop before audio-start")
            self._open = False
            hyp = await self._finish(self._recognizer)
            self.service.utterances += 1
            if self.service.streaming:
                await self.write_event(TranscriptStop().event())
            context: dict[str, Any] = {
                "babi": {"mode": hyp.mode.value, "grammar_text": hyp.grammar_text, "free_text": hyp.free_text}
            }
            await self.write_event(Transcript(text=hyp.text, language=self._language, context=context).event())
            log.debug("transcribed %.2f s of audio: %r", self._audio_s, hyp.text)
        elif event.type == CLEANED_AUDIO:
            self._cleaned = event.payload
        return True

    async def _finish(self, recognizer: Recognizer) -> Hypothesis:
        """The transcript; a babi client gets the grammar readings first, before the free
        recognizer is finished, as the local front end decides on them."""
        if not self._readings:
            return await recognizer.finish()
        readings, cleaned = await recognizer.finish_grammars()
        data = {"readings": [[r.text, r.score] for r in readings], "cleaned": [[r.text, r.score] for r in cleaned]}
        await self.write_event(Event(type=READINGS, data=data))
        return recognizer.hypothesis(readings, await recognizer.finish_free())

    async def _recognizer_for(self, kind: _Kind) -> Recognizer:
        if self._recognizer is not None and self._recognizer_kind == kind:
            return self._recognizer
        await self._close_recognizer()
        self._recognizer = await self.service.take(kind)
        self._recognizer_kind = kind
        return self._recognizer

    async def _close_recognizer(self) -> None:
        recognizer, self._recognizer, was_open, self._open = self._recognizer, None, self._open, False
        kind, self._recognizer_kind = self._recognizer_kind, None
        if recognizer is None or kind is None:
            return
        if was_open:
            await recognizer.reset()
        await self.service.give_back(kind, recognizer)

    async def disconnect(self) -> None:
        await self._close_recognizer()


def _settings(babi: dict[str, Any]) -> tuple[int, bool]:
    """A babi client's decision settings from the ``transcribe`` context."""
    alternatives = babi.get("alternatives", 0)
    cleaned = babi.get("cleaned_grammar", False)
    if not isinstance(alternatives, int) or isinstance(alternatives, bool) or not 0 <= alternatives <= MAX_ALTERNATIVES:
        raise BabiError(
            f"transcribe context babi.alternatives: a whole number 0-{MAX_ALTERNATIVES}, got {alternatives!r}"
        )
    if not isinstance(cleaned, bool):
        raise BabiError(f"transcribe context babi.cleaned_grammar: true or false, got {cleaned!r}")
    return alternatives, cleaned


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
