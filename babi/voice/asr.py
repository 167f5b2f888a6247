"""Streaming speech recognition with vosk, off the event loop.

Kaldi decoding is CPU work that would stall the loop, so every call into vosk runs on
one dedicated worker thread (a single-thread executor: calls stay ordered and the
recognizer is never touched from two threads). The model is loaded once per process
and shared.

Modes: ``grammar`` decodes against the command phrases plus ``[unk]`` (robust for short
commands, useless for chat); ``free`` is the model's full vocabulary; ``both`` runs the
two on the same audio and takes the grammar result only when it is exactly one command
phrase, else the free text (so "can I chat with you", which the grammar hears as
"come on [unk]", stays chat).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from babi.config import AsrConfig, AsrMode
from babi.errors import ConfigError, ModelError
from babi.intents import normalize_text
from babi.voice.capture.source import SAMPLE_RATE
from babi.voice.model import resolve_model_path

log = logging.getLogger(__name__)

UNK = "[unk]"


@dataclass(frozen=True, slots=True)
class Hypothesis:
    """What one utterance was recognized as."""

    text: str
    mode: AsrMode
    """Which recognizer the text came from (GRAMMAR or FREE)."""
    grammar_text: str | None = None
    free_text: str | None = None

    @property
    def is_empty(self) -> bool:
        return not self.text


def strip_unk(text: str) -> str:
    return " ".join(w for w in text.split() if w != UNK)


def command_in(text: str | None, phrases: tuple[str, ...]) -> str | None:
    """`text` if it is exactly one of `phrases`.

    Exact on purpose: allowing unknown words around the phrase ("[unk] close") let
    chat sentences through as commands (measured: "what is Newton's first law" in noise
    committed as "close", "open" and "rotate"), and the intent stage still finds a
    command inside free text.
    """
    return text if text and text in phrases else None


_models: dict[Path, Any] = {}
_models_lock = threading.Lock()


def load_model(path: Path) -> Any:
    """The vosk Model at `path`, loaded once per process (it is read-only once built)."""
    import vosk

    key = path.resolve()
    with _models_lock:
        model = _models.get(key)
        if model is None:
            vosk.SetLogLevel(-1)
            try:
                model = vosk.Model(str(key))
            except Exception as exc:
                raise ModelError(f"vosk cannot load the model at {key}: {exc}") from exc
            _models[key] = model
        return model


class _Stream:
    """One KaldiRecognizer and the text of the segments it already closed.

    `renew` replaces the KaldiRecognizer with a fresh one: each recognizer composes its
    decoding graph lazily and caches every state it ever expanded (RSS grows by
    100-170 MB over the benchmark, alphacep/vosk-api#209); vosk itself only rebuilds it
    after about 10 minutes of audio.
    """

    def __init__(self, factory: Callable[[], Any]) -> None:
        self._factory = factory
        self.rec = factory()
        self.segments: list[str] = []
        self.audio_s = 0.0
        """Audio decoded since the recognizer was made."""
        self.renewals = 0

    def accept(self, pcm: bytes) -> None:
        self.audio_s += len(pcm) / (2 * SAMPLE_RATE)
        if self.rec.AcceptWaveform(pcm):
            self._keep(self.rec.Result())

    def renew(self) -> None:
        self.rec = None
        self.rec = self._factory()
        self.audio_s = 0.0
        self.renewals += 1

    def _keep(self, result_json: str) -> None:
        text = json.loads(result_json).get("text", "")
        if text:
            self.segments.append(text)

    def partial(self) -> str:
        current = json.loads(self.rec.PartialResult()).get("partial", "")
        return " ".join(" ".join([*self.segments, current]).split())

    def final(self) -> str:
        self._keep(self.rec.FinalResult())
        text = " ".join(" ".join(self.segments).split())
        self.segments.clear()
        return text

    def reset(self) -> None:
        self.rec.Reset()
        self.segments.clear()


@dataclass(slots=True)
class RecognizerStats:
    frames: int = 0
    audio_s: float = 0.0
    busy_s: float = 0.0
    """Worker-thread time spent in vosk."""
    utterances: int = 0


def _log_renew_failure(future: asyncio.Future[Any]) -> None:
    if not future.cancelled() and future.exception() is not None:
        log.error("renewing a vosk recognizer failed", exc_info=future.exception())


class Recognizer:
    """Streaming recognition of one utterance at a time; use ``async with``.

    In ``both`` mode the grammar and free recognizers each get their own worker
    thread: the small model's free decoder expands its lookahead graph lazily and
    stalls for 80-300 ms on some frames, and the grammar partials that drive the early
    commit must not queue behind it. Each thread is FIFO, so audio stays in order.
    """

    def __init__(self, config: AsrConfig, phrases: list[str]) -> None:
        self.config = config
        self.phrases = tuple(dict.fromkeys(p for p in map(normalize_text, phrases) if p))
        if config.mode is not AsrMode.FREE and not self.phrases:
            raise ConfigError("grammar recognition needs at least one command phrase")
        self.stats = RecognizerStats()
        self._lead_executor: ThreadPoolExecutor | None = None
        self._side_executor: ThreadPoolExecutor | None = None
        self._grammar: _Stream | None = None
        self._free: _Stream | None = None
        self._side_pending: list[asyncio.Future[Any]] = []
        self._stats_lock = threading.Lock()
        self._dirty = False

    async def __aenter__(self) -> Self:
        path = resolve_model_path(self.config.model_path, self.config.lang)
        self._lead_executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="babi-asr")
        if self.config.mode is AsrMode.BOTH:
            self._side_executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="babi-asr-free")
        try:
            await self._call(self._build, path)
        except BaseException:
            await self.__aexit__(None, None, None)
            raise
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        for executor in (self._lead_executor, self._side_executor):
            if executor is not None:
                executor.shutdown(wait=False, cancel_futures=True)
        self._lead_executor = self._side_executor = None
        self._side_pending.clear()
        self._grammar = self._free = None

    def _build(self, path: Path) -> None:
        import vosk

        model = load_model(path)
        rate = float(self.config.sample_rate)
        if self.config.mode is not AsrMode.FREE:
            grammar = json.dumps([*self.phrases, UNK])
            self._grammar = _Stream(lambda: vosk.KaldiRecognizer(model, rate, grammar))
        if self.config.mode is not AsrMode.GRAMMAR:
            self._free = _Stream(lambda: vosk.KaldiRecognizer(model, rate))

    async def _call(self, fn: Any, *args: Any) -> Any:
        if self._lead_executor is None:
            raise ModelError("the recognizer is not open (use `async with`)")
        return await asyncio.get_running_loop().run_in_executor(self._lead_executor, fn, *args)

    @property
    def _lead(self) -> _Stream:
        lead = self._grammar or self._free
        assert lead is not None
        return lead

    def _timed(self, fn: Any, *args: Any) -> Any:
        t0 = time.thread_time()
        try:
            return fn(*args)
        finally:
            dt = time.thread_time() - t0
            with self._stats_lock:
                self.stats.busy_s += dt

    def _accept_lead(self, pcm: bytes) -> str:
        lead = self._lead

        def accept() -> str:
            lead.accept(pcm)
            return lead.partial()

        text: str = self._timed(accept)
        return text

    async def begin(self) -> None:
        """Start an utterance, dropping audio left over from one that was never finished
        (a front end cancelled mid-utterance with a shared recognizer)."""
        if self._dirty:
            await self.reset()

    async def accept(self, pcm: bytes) -> str:
        """Feed audio of the current utterance; returns the lead recognizer's running text."""
        self._dirty = True
        if self._side_executor is not None and self._free is not None:
            loop = asyncio.get_running_loop()
            self._side_pending.append(loop.run_in_executor(self._side_executor, self._timed, self._free.accept, pcm))
        partial: str = await self._call(self._accept_lead, pcm)
        self.stats.frames += 1
        self.stats.audio_s += len(pcm) / (2 * self.config.sample_rate)
        return partial

    async def _drain_side(self) -> None:
        pending, self._side_pending = self._side_pending, []
        if pending:
            await asyncio.gather(*pending)

    async def finish(self) -> Hypothesis:
        """Close the utterance and return its text; the recognizer is ready for the next."""
        grammar = free = None
        if self._grammar is not None:
            grammar = await self._call(self._timed, self._grammar.final)
        if self._free is not None:
            if self._side_executor is not None:
                await self._drain_side()
                loop = asyncio.get_running_loop()
                free = await loop.run_in_executor(self._side_executor, self._timed, self._free.final)
            else:
                free = await self._call(self._timed, self._free.final)
        self._dirty = False
        self.stats.utterances += 1
        self._renew_worn()
        return self.choose(grammar, free)

    def _renew_worn(self) -> None:
        """Queue fresh recognizers behind the utterance just closed: the result is not
        held up, and the next utterance's audio waits in the same FIFO for the few
        milliseconds it takes."""
        limit = self.config.renew_after_s
        if limit <= 0:
            return
        loop = asyncio.get_running_loop()
        for stream, executor in (
            (self._grammar, self._lead_executor),
            (self._free, self._side_executor or self._lead_executor),
        ):
            if stream is None or executor is None or stream.audio_s < limit:
                continue
            future = loop.run_in_executor(executor, self._timed, stream.renew)
            if executor is self._side_executor:
                self._side_pending.append(future)
            else:
                future.add_done_callback(_log_renew_failure)

    async def reset(self) -> None:
        """Drop the current utterance unheard."""
        self._dirty = False
        if self._grammar is not None:
            await self._call(self._grammar.reset)
        if self._free is not None:
            if self._side_executor is not None:
                await self._drain_side()
                await asyncio.get_running_loop().run_in_executor(self._side_executor, self._free.reset)
            else:
                await self._call(self._free.reset)
        self._renew_worn()

    def choose(self, grammar: str | None, free: str | None) -> Hypothesis:
        if self.config.mode is AsrMode.GRAMMAR:
            return Hypothesis(strip_unk(grammar or ""), AsrMode.GRAMMAR, grammar_text=grammar)
        if self.config.mode is AsrMode.FREE:
            return Hypothesis(free or "", AsrMode.FREE, free_text=free)
        command = command_in(grammar, self.phrases)
        if command is not None:
            return Hypothesis(command, AsrMode.GRAMMAR, grammar_text=grammar, free_text=free)
        return Hypothesis(free or "", AsrMode.FREE, grammar_text=grammar, free_text=free)

    @property
    def renewals(self) -> int:
        """How many times a KaldiRecognizer was replaced by a fresh one."""
        return sum(s.renewals for s in (self._grammar, self._free) if s is not None)

    @property
    def partial_mode(self) -> AsrMode:
        """Which recognizer `accept`'s partial text comes from."""
        return AsrMode.GRAMMAR if self.config.mode is not AsrMode.FREE else AsrMode.FREE
