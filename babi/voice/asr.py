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
import ctypes
import functools
import hashlib
import json
import logging
import os
import shutil
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, Self

from babi.config import AsrConfig, AsrMode
from babi.errors import ConfigError, ModelError
from babi.intents import normalize_text
from babi.voice.capture.source import SAMPLE_RATE
from babi.voice.model import resolve_model_path

log = logging.getLogger(__name__)

UNK = "[unk]"


@dataclass(frozen=True, slots=True)
class Alternative:
    """One of a recognizer's n best readings of an utterance: its text and vosk's score
    for it (the path's total log-likelihood, graph plus acoustic: higher is better, and
    differences between readings of the same audio are what carry meaning)."""

    text: str
    score: float


@dataclass(frozen=True, slots=True)
class Hypothesis:
    """What one utterance was recognized as."""

    text: str
    mode: AsrMode
    """Which recognizer the text came from (GRAMMAR or FREE)."""
    grammar_text: str | None = None
    free_text: str | None = None
    readings: tuple[Alternative, ...] = ()
    """The grammar recognizer's n best readings, best first (`babi.voice.decision`)."""

    @property
    def is_empty(self) -> bool:
        return not self.text


class StreamingRecognizer(Protocol):
    """What the voice front end needs of a recognizer: `Recognizer` (local vosk), a remote
    Wyoming service (`babi.wyoming.asr_client.WyomingRecognizer`), or the two behind each
    other (`babi.voice.fallback.FallbackRecognizer`).

    Finishing comes in two steps, because the two recognizers finish at different times:
    the grammar readings decide a command, and the command must not wait for the free
    text, which only chat (or a second opinion) needs."""

    async def __aenter__(self) -> Self: ...

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...

    async def begin(self) -> None: ...

    async def accept(self, pcm: bytes, free_pcm: bytes | None = None) -> str:
        """Feed audio; the running (grammar) text. `free_pcm`: the same audio cleaned."""
        ...

    async def finish_grammars(self) -> tuple[list[Alternative], list[Alternative]]:
        """The n best readings of the audio as it came and of the cleaned audio."""
        ...

    def finish_free_later(self) -> asyncio.Future[str | None]:
        """The free recognizer's text, queued behind `finish_grammars`; await it before
        the next `begin`."""
        ...

    async def finish_free(self) -> str | None: ...

    async def reset(self) -> None: ...


class RecognizerFactory(Protocol):
    """How a front end gets its recognizer for its grammar: `Recognizer` itself, or the
    daemon's remote-with-local-fallback (``voice.asr.backend = "wyoming"``)."""

    def __call__(
        self, config: AsrConfig, phrases: list[str], *, alternatives: int = 0, cleaned_grammar: bool = False
    ) -> StreamingRecognizer: ...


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


_models: dict[tuple[Path, int | None], Any] = {}
_models_lock = threading.Lock()


_VIEW_OPTIONS = {
    "mfcc.conf": ("--dither=0",),
    "model.conf": (
        "--endpoint.rule1.min-trailing-silence=1000",
        "--endpoint.rule2.min-trailing-silence=1000",
        "--endpoint.rule3.min-trailing-silence=1000",
        "--endpoint.rule4.min-trailing-silence=1000",
        "--endpoint.rule5.min-utterance-length=1000",
    ),
}
"""What the view adds to the model's config files (Kaldi takes the last value given)."""


def decoding_dir(path: Path, max_active: int | None = None) -> Path:
    """A view of the model at `path` that decodes the same audio the same way every time,
    one utterance as the VAD cut it.

    Kaldi dithers the waveform before computing features (``--dither=1.0`` unless the
    model's mfcc.conf says otherwise, and vosk's small models do not), drawing the noise
    from the C library's one global ``rand()``: every decode in the process advances it,
    so a clip decodes differently after any other decode, and two recognizers decoding
    at once in two threads interleave their draws differently on every run (the
    "history-dependent" results of alphacep/vosk-api#868, measured here: the grammar
    score of one clip changed on each of six repeats, in the same sequence in every new
    process). The view adds ``--dither=0`` to the feature config; the front end adds its
    own dither instead, from a generator seeded per utterance (`Dither`).

    Kaldi's endpointer is switched off too (its rules wait 1000 s): with the model's own
    rules vosk closed a segment after 0.5 s of trailing silence, before the VAD ended the
    utterance, and the n best readings of that segment were lost (the final result held
    the empty tail and its score, so a command reading had no rival). The VAD and the
    front end decide where an utterance ends.

    `max_active` caps the decoder's active states (Kaldi's ``--max-active``; the small
    English model says 3000): vosk 0.3.45 reads the search limits from the model's
    config only, so they are the view's too, and every recognizer of the model has them.

    The view is symlinks to the model with the two config files rewritten, in the user
    cache dir.
    """
    import platformdirs

    path = path.resolve()
    conf = path / "conf"
    texts = {name: (conf / name).read_text() if (conf / name).is_file() else None for name in _VIEW_OPTIONS}
    if texts["mfcc.conf"] is None:
        return path
    options = dict(_VIEW_OPTIONS)
    if max_active is not None:
        options["model.conf"] = (*options["model.conf"], f"--max-active={max_active}")
    rewritten = {
        name: (text or "").rstrip("\n") + "\n" + "".join(f"{o}\n" for o in added)
        for name, added in options.items()
        if (text := texts[name]) is not None or name == "model.conf"
    }
    digest = hashlib.sha256("\n".join([str(path), *rewritten.values()]).encode()).hexdigest()[:12]
    view = Path(platformdirs.user_cache_dir("babi")) / "vosk-views" / f"{path.name}-{digest}"
    if not all((view / "conf" / name).is_file() for name in rewritten):
        tmp = view.with_name(f"{view.name}.{os.getpid()}.tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        (tmp / "conf").mkdir(parents=True)
        for entry in path.iterdir():
            if entry.name != "conf":
                (tmp / entry.name).symlink_to(entry)
        for entry in conf.iterdir():
            if entry.name not in rewritten:
                (tmp / "conf" / entry.name).symlink_to(entry)
        for name, text in rewritten.items():
            (tmp / "conf" / name).write_text(text)
        try:
            tmp.rename(view)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if not (view / "conf" / "mfcc.conf").is_file():
                raise
    return view


def load_model(path: Path, max_active: int | None = None) -> Any:
    """The vosk Model at `path` (through `decoding_dir`), loaded once per process and
    setting; it is read-only once built, so recognizers in several threads share it."""
    import vosk

    key = (path.resolve(), max_active)
    with _models_lock:
        model = _models.get(key)
        if model is None:
            vosk.SetLogLevel(-1)
            try:
                model = vosk.Model(str(decoding_dir(key[0], max_active)))
            except ModelError:
                raise
            except Exception as exc:
                raise ModelError(f"vosk cannot load the model at {key[0]}: {exc}") from exc
            _models[key] = model
        return model


class Dither:
    """What Kaldi's dither did, without its global state: Gaussian noise of one LSB added
    to the samples, from a generator that starts over at every utterance, so an
    utterance's audio decodes to the same result whatever was decoded before. Without
    any dither, digital silence (a muted or synthetic input) gives the network features
    it never saw in training: measured on the tuning corpus, clean command accuracy 77 %
    without dither, 91 % with it."""

    def __init__(self, seed: int = 0) -> None:
        import numpy as np

        self.seed = seed
        self._np = np
        self._rng = np.random.default_rng(seed)

    def restart(self) -> None:
        self._rng = self._np.random.default_rng(self.seed)

    def noise(self, samples: int) -> Any:
        return self._rng.standard_normal(samples, dtype=self._np.float32)

    def add(self, pcm: bytes, noise: Any) -> bytes:
        np = self._np
        x = np.frombuffer(pcm, dtype="<i2").astype(np.float32) + noise
        out: bytes = np.clip(np.rint(x), -32768, 32767).astype("<i2").tobytes()
        return out

    def apply(self, pcm: bytes) -> bytes:
        return self.add(pcm, self.noise(len(pcm) // 2))


class _Stream:
    """One KaldiRecognizer and the text of the segments it already closed.

    `renew` replaces the KaldiRecognizer with a fresh one: each recognizer composes its
    decoding graph lazily and caches every state it ever expanded (RSS grows by
    100-170 MB over the benchmark, alphacep/vosk-api#209); vosk itself only rebuilds it
    after about 10 minutes of audio.
    """

    def __init__(self, factory: Callable[[], Any], alternatives: int = 0) -> None:
        self._factory = factory
        self.alternatives = alternatives
        self.rec = self._make()
        self.segments: list[str] = []
        self.audio_s = 0.0
        """Audio decoded since the recognizer was made."""
        self.renewals = 0

    def _make(self) -> Any:
        rec = self._factory()
        if self.alternatives:
            rec.SetMaxAlternatives(self.alternatives)
        return rec

    def accept(self, pcm: bytes) -> None:
        self.audio_s += len(pcm) / (2 * SAMPLE_RATE)
        if self.rec.AcceptWaveform(pcm):
            best = self._parse(self.rec.Result())
            if best and best[0].text:
                self.segments.append(best[0].text)

    def renew(self) -> None:
        self.rec = None
        _trim_heap()
        self.rec = self._make()
        self.audio_s = 0.0
        self.renewals += 1

    @staticmethod
    def _parse(result_json: str) -> list[Alternative]:
        result = json.loads(result_json)
        if "alternatives" in result:
            return [
                Alternative(str(a.get("text", "")), float(a.get("confidence", 0.0))) for a in result["alternatives"]
            ]
        return [Alternative(str(result.get("text", "")), 0.0)]

    def partial(self) -> str:
        current = json.loads(self.rec.PartialResult()).get("partial", "")
        return " ".join(" ".join([*self.segments, current]).split())

    def final(self) -> list[Alternative]:
        """The n best readings of the whole utterance (one when alternatives are off);
        segments vosk closed on its own come first, with their best text."""
        head = self.segments
        self.segments = []
        alternatives = self._parse(self.rec.FinalResult()) or [Alternative("", 0.0)]
        return [Alternative(" ".join(" ".join([*head, a.text]).split()), a.score) for a in alternatives]

    def reset(self) -> None:
        """Drop the utterance. Through `FinalResult`, not vosk's `Reset`: Reset keeps the
        feature pipeline, whose i-vector has then adapted to the dropped audio, and the
        next utterance decodes otherwise than it would alone (an ad hoc check: 15 of 15 white-noise clips
        after a dropped second of noise, docs/voice.md, "One clip, one result");
        FinalResult starts the next one fresh, as after any utterance heard."""
        self.rec.FinalResult()
        self.segments.clear()


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    try:
        trim: Callable[[int], int] = ctypes.CDLL(None).malloc_trim
    except (AttributeError, OSError):
        return None
    return trim


def _trim_heap() -> None:
    """Give the dropped recognizer's graph cache back to the system: glibc keeps freed
    memory in its arenas, and the next recognizer's cache lands elsewhere (renewing every
    10 s of audio: 33 MB less RSS with it, docs/voice.md, "Memory"). No-op off glibc."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


class _Batch:
    """Audio gathered for a recognizer whose result is read only at the end of an
    utterance (the free one, the cleaned audio's grammar). Fed one 30 ms frame at a time
    in real time, the free recognizer cost 0.156 s of CPU per second of audio, in 240 ms
    batches 0.130, as much as unpaced (docs/voice.md, "Seventh round"). Batches are
    counted in bytes, never in time, so a clip decodes alike paced or fast."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._parts: list[bytes] = []
        self._bytes = 0

    def add(self, pcm: bytes) -> bytes | None:
        """`pcm` added; the batch once it is full, else None."""
        self._parts.append(pcm)
        self._bytes += len(pcm)
        return self.take() if self._bytes >= self.size else None

    def take(self) -> bytes:
        pcm = b"".join(self._parts)
        self.clear()
        return pcm

    def clear(self) -> None:
        self._parts.clear()
        self._bytes = 0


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

    def __init__(
        self, config: AsrConfig, phrases: list[str], *, alternatives: int = 0, cleaned_grammar: bool = False
    ) -> None:
        self.config = config
        self.phrases = tuple(p for p in map(normalize_text, phrases) if p)
        """The grammar: command sentences (and sink words; repeats weigh), ``[unk]`` added."""
        if config.mode is not AsrMode.FREE and not self.phrases:
            raise ConfigError("grammar recognition needs at least one command phrase")
        self.alternatives = alternatives
        self.cleaned_grammar = cleaned_grammar and config.mode is not AsrMode.FREE
        """A second grammar recognizer hears the audio the free one hears (cleaned): its
        readings are a second opinion on a command (`babi.voice.decision`)."""
        self._fed_s = 0.0
        self.stats = RecognizerStats()
        self._dither = Dither()
        self._lead_executor: ThreadPoolExecutor | None = None
        self._side_executor: ThreadPoolExecutor | None = None
        self._grammar: _Stream | None = None
        self._grammar_cleaned: _Stream | None = None
        self._free: _Stream | None = None
        self._side_pending: list[asyncio.Future[Any]] = []
        size = 2 * config.sample_rate * config.batch_ms // 1000
        self._free_batch = _Batch(size)
        self._cleaned_batch = _Batch(size)
        self._stats_lock = threading.Lock()
        self._dirty = False
        self._closed_renewals = 0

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
        self._free_batch.clear()
        self._cleaned_batch.clear()
        self._closed_renewals = self.renewals
        self._grammar = self._grammar_cleaned = self._free = None

    def _build(self, path: Path) -> None:
        import vosk

        model = load_model(path, self.config.max_active)
        rate = float(self.config.sample_rate)
        if self.config.mode is not AsrMode.FREE:
            grammar = json.dumps([*self.phrases, UNK])
            self._grammar = _Stream(lambda: vosk.KaldiRecognizer(model, rate, grammar), self.alternatives)
            if self.cleaned_grammar:
                self._grammar_cleaned = _Stream(lambda: vosk.KaldiRecognizer(model, rate, grammar), self.alternatives)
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

    def _accept_lead(self, pcm: bytes, cleaned: bytes | None) -> str:
        lead = self._lead
        second = self._grammar_cleaned

        def accept() -> str:
            lead.accept(pcm)
            if second is not None and cleaned:
                second.accept(cleaned)
            return lead.partial()

        text: str = self._timed(accept)
        return text

    async def begin(self) -> None:
        """Start an utterance, dropping audio left over from one that was never finished
        (a front end cancelled mid-utterance with a shared recognizer)."""
        if self._dirty:
            await self.reset()
        self._dither.restart()

    async def accept(self, pcm: bytes, free_pcm: bytes | None = None) -> str:
        """Feed audio of the current utterance; returns the lead recognizer's running text.
        `free_pcm`: the same audio as the free recognizer should hear it (cleaned)."""
        self._dirty = True
        self._fed_s += len(pcm) / (2 * SAMPLE_RATE)
        noise = self._dither.noise(len(pcm) // 2)
        pcm = self._dither.add(pcm, noise)
        free_pcm = pcm if free_pcm is None else self._dither.add(free_pcm, noise)
        if self._side_executor is not None and self._free is not None:
            self._send_free(self._free_batch.add(free_pcm))
        elif self._grammar is None:
            pcm = free_pcm
        cleaned = self._cleaned_batch.add(free_pcm) if self._grammar_cleaned is not None else None
        partial: str = await self._call(self._accept_lead, pcm, cleaned)
        self.stats.frames += 1
        self.stats.audio_s += len(pcm) / (2 * self.config.sample_rate)
        return partial

    def _send_free(self, pcm: bytes | None) -> None:
        if not pcm or self._free is None or self._side_executor is None:
            return
        loop = asyncio.get_running_loop()
        self._side_pending.append(loop.run_in_executor(self._side_executor, self._timed, self._free.accept, pcm))

    async def _drain_side(self) -> None:
        pending, self._side_pending = self._side_pending, []
        if pending:
            await asyncio.gather(*pending)

    async def finish(self) -> Hypothesis:
        """Close the utterance and return its text; the recognizer is ready for the next."""
        readings = await self.finish_grammar()
        return self.hypothesis(readings, await self.finish_free())

    def hypothesis(self, readings: list[Alternative], free: str | None) -> Hypothesis:
        """The utterance's text from its grammar readings and free text, as `finish` gives it."""
        hyp = self.choose(readings[0].text if readings else None, free)
        return Hypothesis(hyp.text, hyp.mode, hyp.grammar_text, hyp.free_text, tuple(readings))

    async def finish_grammar(self) -> list[Alternative]:
        """Close the grammar recognizer's utterance: its n best readings (none in free mode)."""
        readings, _ = await self.finish_grammars()
        return readings

    async def finish_grammars(self) -> tuple[list[Alternative], list[Alternative]]:
        """Close the grammar recognizers' utterance: the n best readings of the audio as
        it came and of the cleaned audio (none without `cleaned_grammar`)."""
        if self._grammar is None:
            return [], []
        grammar, second = self._grammar, self._grammar_cleaned
        rest = self._cleaned_batch.take()

        def final() -> tuple[list[Alternative], list[Alternative]]:
            if second is not None and rest:
                second.accept(rest)
            return grammar.final(), second.final() if second is not None else []

        readings: tuple[list[Alternative], list[Alternative]] = await self._call(self._timed, final)
        return readings

    async def finish_free(self) -> str | None:
        """Close the free recognizer's utterance (after every frame it was fed) and end the
        utterance; None in grammar mode."""
        return await self.finish_free_later()

    def finish_free_later(self) -> asyncio.Future[str | None]:
        """`finish_free`, queued now: what was fed before is decoded first, what is fed
        after belongs to the next utterance, whenever the returned future is awaited."""
        loop = asyncio.get_running_loop()
        self._dirty = False
        self.stats.utterances += 1
        done: asyncio.Future[str | None]
        if self._free is None:
            done = loop.create_future()
            done.set_result(None)
        else:
            self._send_free(self._free_batch.take())
            stream = self._free

            def final() -> str:
                return stream.final()[0].text

            executor = self._side_executor or self._lead_executor
            done = loop.run_in_executor(executor, self._timed, final)
            if self._side_executor is not None:
                self._side_pending.append(done)
        self._renew_worn()
        return done

    def _renew_worn(self) -> None:
        """Queue fresh recognizers behind the utterance just closed: the result is not
        held up, and the next utterance's audio waits in the same FIFO for the few
        milliseconds it takes."""
        limit = self.config.renew_after_s
        # Counted here, on the loop, as fed: the worker threads may still be decoding it,
        # and whether a recognizer is renewed must not depend on how far they got.
        if limit <= 0 or self._fed_s < limit:
            return
        self._fed_s = 0.0
        loop = asyncio.get_running_loop()
        for stream, executor in (
            (self._grammar, self._lead_executor),
            (self._grammar_cleaned, self._lead_executor),
            (self._free, self._side_executor or self._lead_executor),
        ):
            if stream is None or executor is None:
                continue
            future = loop.run_in_executor(executor, self._timed, stream.renew)
            if executor is self._side_executor:
                self._side_pending.append(future)
            else:
                future.add_done_callback(_log_renew_failure)

    async def reset(self) -> None:
        """Drop the current utterance unheard."""
        self._dirty = False
        self._free_batch.clear()
        self._cleaned_batch.clear()
        if self._grammar is not None:
            await self._call(self._grammar.reset)
        if self._grammar_cleaned is not None:
            await self._call(self._grammar_cleaned.reset)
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
        """How many times a KaldiRecognizer was replaced by a fresh one, also once closed."""
        streams = (self._grammar, self._grammar_cleaned, self._free)
        return self._closed_renewals + sum(s.renewals for s in streams if s is not None)
