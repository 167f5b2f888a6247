"""An optional wake word (config ``[voice.wake]``, off by default as in the thesis, 4.2).

With it on, BaBi acts on what it hears only after its wake word ("okay nabu", "hey
jarvis", "hey mycroft", "alexa"), for ``window_s`` seconds after the wake word or after
the last utterance it acted on; the stop word always gets through (``bypass = "stop"``),
and the commands too with ``bypass = "commands"``, so only chat needs the wake word.

Detectors, behind `WakeDetector`: `MicroWakeDetector` runs pymicro-wakeword in-process (its
wheel ships the four models, ~2-8 ms of CPU per second of audio here); the Wyoming client
(`babi.wyoming.wake_client`) streams the audio to a wake word service such as
openWakeWord, with the local detector behind it (`FallbackWake`) when the service is down.
`WakeTap` feeds every frame the microphone gives to the detector, on its way to the VAD.
Positions are stream seconds (`AudioFrame.pos`), so the gate gives the same answers at
any pace, files and tests included.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import re
from collections.abc import AsyncIterator, Callable, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Protocol, Self

from babi.config import WakeConfig
from babi.errors import ConfigError, ServiceError
from babi.intents import normalize_text
from babi.voice.capture.source import SAMPLE_RATE, AudioFrame, AudioSource

log = logging.getLogger(__name__)

MICRO_MODELS = {"okay_nabu": "okay_nabu", "ok_nabu": "okay_nabu", "hey_jarvis": "hey_jarvis", "hey_mycroft": "hey_mycroft", "alexa": "alexa"}  # fmt: skip
"""Wake word names (openWakeWord's spelling too) -> pymicro-wakeword's built-in model."""
REFRACTORY_S = 1.0
"""One wake word, one detection: the model's window keeps firing for a moment after it."""


@dataclass(frozen=True, slots=True)
class WakeDetection:
    name: str
    pos: float
    """Stream seconds at which the wake word was heard."""
    engine: str


class WakeDetector(Protocol):
    name: str

    async def __aenter__(self) -> Self: ...

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...

    async def process(self, pcm: bytes, pos: float) -> list[WakeDetection]:
        """Hear `pcm` (16 kHz mono int16, ending at stream second `pos`); the detections so far."""
        ...


class MicroWakeDetector:
    """pymicro-wakeword in-process: one built-in model, fed 10 ms feature windows."""

    name = "micro"

    def __init__(self, model: str) -> None:
        if model not in MICRO_MODELS:
            raise ConfigError(f"no built-in pymicro-wakeword model {model!r}")
        self.model = MICRO_MODELS[model]
        self._mww: Any = None
        self._features: Any = None
        self._last = -REFRACTORY_S

    async def __aenter__(self) -> Self:
        def load() -> tuple[Any, Any]:
            from pymicro_wakeword import MicroWakeWord, MicroWakeWordFeatures, Model

            return MicroWakeWord.from_builtin(Model(self.model)), MicroWakeWordFeatures()

        try:
            self._mww, self._features = await asyncio.to_thread(load)
        except (ImportError, OSError) as exc:
            raise ConfigError(f"pymicro-wakeword cannot load {self.model}: {exc}") from None
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._mww = self._features = None

    async def process(self, pcm: bytes, pos: float) -> list[WakeDetection]:
        if self._mww is None:
            return []
        found = []
        for features in self._features.process_streaming(pcm):
            if self._mww.process_streaming(features) and pos - self._last >= REFRACTORY_S:
                self._last = pos
                found.append(WakeDetection(self.model, pos, self.name))
        return found


class FallbackWake:
    """A remote detector with the local one behind it: while the service is down, the
    local model listens (fed the last two seconds first, so a wake word said as the service
    died is not lost), and a background task reconnects every ``retry_s``."""

    name = "wyoming"

    def __init__(self, primary: WakeDetector, fallback: WakeDetector, *, retry_s: float = 15.0) -> None:
        self.primary = primary
        self.fallback = fallback
        self.retry_s = retry_s
        self.failing = False
        self.failures = 0
        self.last_error: str | None = None
        self._recent: collections.deque[tuple[bytes, float]] = collections.deque()
        self._recent_s = 0.0
        self._reconnect: asyncio.Task[None] | None = None
        self._primary_open = False

    async def __aenter__(self) -> Self:
        await self.fallback.__aenter__()
        try:
            await self.primary.__aenter__()
            self._primary_open = True
        except ServiceError as exc:
            self._failed(exc)
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._reconnect is not None:
            self._reconnect.cancel()
            await asyncio.wait({self._reconnect})
        try:
            if self._primary_open:
                await self.primary.__aexit__(exc_type, exc, tb)
        finally:
            await self.fallback.__aexit__(exc_type, exc, tb)

    @property
    def using_primary(self) -> bool:
        return self._primary_open and not self.failing

    async def process(self, pcm: bytes, pos: float) -> list[WakeDetection]:
        self._keep(pcm, pos)
        if self.using_primary:
            try:
                return await self.primary.process(pcm, pos)
            except ServiceError as exc:
                self._failed(exc)
                await self._close_primary()
                found: list[WakeDetection] = []
                for old, old_pos in list(self._recent):
                    found += await self.fallback.process(old, old_pos)
                return found
        if self._reconnect is None or self._reconnect.done():
            self._reconnect = asyncio.create_task(self._retry_later(), name="babi-wake-reconnect")
        return await self.fallback.process(pcm, pos)

    def _keep(self, pcm: bytes, pos: float) -> None:
        self._recent.append((pcm, pos))
        self._recent_s += len(pcm) / (2 * SAMPLE_RATE)
        while self._recent_s > 2.0 and len(self._recent) > 1:
            old, _ = self._recent.popleft()
            self._recent_s -= len(old) / (2 * SAMPLE_RATE)

    async def _retry_later(self) -> None:
        await asyncio.sleep(self.retry_s)
        try:
            await self.primary.__aenter__()
        except ServiceError as exc:
            self.last_error = str(exc)
            log.debug("wake word service still down: %s", exc)
            return
        self._primary_open = True
        log.warning("wake word service is back after %d failure(s)", self.failures)
        self.failing = False
        self.failures = 0

    async def _close_primary(self) -> None:
        if self._primary_open:
            self._primary_open = False
            try:
                await self.primary.__aexit__(None, None, None)
            except ServiceError:
                pass

    def _failed(self, exc: ServiceError) -> None:
        self.failures += 1
        self.last_error = str(exc)
        if not self.failing:
            self.failing = True
            log.warning("%s; the local wake word model listens until it is back (retry every %g s)", exc, self.retry_s)


def create_wake_detector(config: WakeConfig) -> WakeDetector:
    if config.engine == "micro":
        return MicroWakeDetector(config.model)
    from babi.wyoming.wake_client import WyomingWakeDetector

    remote = WyomingWakeDetector(config.uri, [config.model], timeout_s=config.timeout_s)
    if not config.fallback:
        return remote
    if config.model not in MICRO_MODELS:
        log.warning("no local model for wake word %r: no fallback while the service is down", config.model)
        return remote
    return FallbackWake(remote, MicroWakeDetector(config.model), retry_s=config.retry_s)


class WakeGate:
    """Decides, per heard utterance, whether BaBi acts on it, and on which words.

    The utterance that holds the wake word is the wake word's own: when it ends right
    after the wake word (within ``WAKE_TAIL_S``) it is consumed - BaBi is now listening,
    "alexa" is not chat - and when the person went on in one breath ("alexa, open") the
    wake words are cut from its front and the rest is acted on.
    """

    WAKE_TAIL_S = 0.35

    def __init__(
        self,
        config: WakeConfig,
        *,
        stop_words: Sequence[str] = ("stop",),
        is_command: Callable[[str], bool] = lambda text: False,
    ) -> None:
        self.config = config
        self.stop_words = tuple(normalize_text(w) for w in stop_words)
        self.is_command = is_command
        self.wakes = 0
        self.refused = 0
        self.consumed = 0
        self._wake: WakeDetection | None = None
        self._awake_from: float | None = None
        self._woke = asyncio.Event()

    def reset(self) -> None:
        """A new audio stream begins (positions start again at 0): asleep."""
        self._wake = None
        self._awake_from = None

    def woke(self, detection: WakeDetection) -> None:
        self.wakes += 1
        self._wake = detection
        self._awake_from = detection.pos
        self._woke.set()

    def _awake_for(self, start: float, end: float) -> bool:
        """The wake word came during this utterance, or at most ``window_s`` before it."""
        w = self._awake_from
        return w is not None and w <= end + 0.5 and start <= w + self.config.window_s

    async def admit(self, text: str, start: float, end: float, *, wait_s: float = 0.0) -> str | None:
        """The words to act on in an utterance heard between stream seconds `start` and
        `end`, or None to ignore it. `wait_s`: how long a remote detector's answer may
        still be on its way."""
        if not self.config.enabled:
            return text
        normalized = f" {normalize_text(text)} "
        if self.config.bypass != "none" and any(f" {w} " in normalized for w in self.stop_words):
            return text
        if self.config.bypass == "commands" and self.is_command(text):
            return text
        if not self._awake_for(start, end) and wait_s > 0:
            self._woke.clear()
            try:
                async with asyncio.timeout(wait_s):
                    while not self._awake_for(start, end):
                        await self._woke.wait()
                        self._woke.clear()
            except TimeoutError:
                pass
        if not self._awake_for(start, end):
            self.refused += 1
            return None
        wake = self._wake
        if wake is not None and start - 0.05 <= wake.pos <= end + 0.5:
            if end - wake.pos < self.WAKE_TAIL_S:
                self.consumed += 1
                self._awake_from = max(end, wake.pos)
                return None
            text = _without_wake_words(text, wake.name)
            if not text:
                self.consumed += 1
                return None
        self._awake_from = max(end, self._awake_from or end)
        return text

    def status(self) -> dict[str, object]:
        return {
            "enabled": self.config.enabled,
            "engine": self.config.engine,
            "model": self.config.model,
            "wakes": self.wakes,
            "refused": self.refused,
            "bypass": self.config.bypass,
        }


def _without_wake_words(text: str, name: str) -> str:
    """`text` without the wake word's words at its front ("alexa open" -> "open")."""
    base = re.sub(r"_v\d.*$", "", name.lower())
    wake = set(base.split("_")) | ({"ok", "okay"} if {"ok", "okay"} & set(base.split("_")) else set())
    words = normalize_text(text).split()
    while words and words[0] in wake:
        words.pop(0)
    return " ".join(words)


class WakeTap:
    """An `AudioSource` that shows every frame to the wake word detector on its way."""

    def __init__(self, source: AudioSource, detector: WakeDetector, on_wake: Callable[[WakeDetection], None]) -> None:
        self.source = source
        self.detector = detector
        self.on_wake = on_wake
        self.frame_ms = source.frame_ms

    async def __aenter__(self) -> Self:
        await self.detector.__aenter__()
        try:
            await self.source.__aenter__()
        except BaseException:
            await self.detector.__aexit__(None, None, None)
            raise
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            await self.source.__aexit__(exc_type, exc, tb)
        finally:
            await self.detector.__aexit__(exc_type, exc, tb)

    async def __aiter__(self) -> AsyncIterator[AudioFrame]:
        async for frame in self.source:
            try:
                detections = await self.detector.process(frame.pcm, frame.pos)
            except ServiceError as exc:
                log.warning("wake word detection failed: %s", exc)
                detections = []
            for detection in detections:
                log.info("wake word %s at %.2f s (%s)", detection.name, detection.pos, detection.engine)
                self.on_wake(detection)
            yield frame
