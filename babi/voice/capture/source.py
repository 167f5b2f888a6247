"""The `AudioSource` seam and the framing/pacing every source shares."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from dataclasses import dataclass
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

import numpy as np

SAMPLE_RATE = 16_000
SAMPLE_WIDTH = 2
VALID_FRAME_MS = (10, 20, 30)


def frame_bytes(frame_ms: int, sample_rate: int = SAMPLE_RATE) -> int:
    return sample_rate * frame_ms // 1000 * SAMPLE_WIDTH


@dataclass(frozen=True, slots=True)
class AudioFrame:
    """One frame of 16 kHz mono int16 PCM.

    `pos` (stream seconds at the frame's end) says where in the audio we are, whatever
    the pace; `t` (loop time when the frame's last sample was available) is what
    latencies are measured from, and only means wall time for paced sources.
    """

    pcm: bytes
    pos: float
    t: float

    @property
    def duration(self) -> float:
        return len(self.pcm) / (SAMPLE_RATE * SAMPLE_WIDTH)

    @property
    def level_db(self) -> float:
        """RMS level in dB below full scale (-120 for digital silence)."""
        samples = np.frombuffer(self.pcm, dtype="<i2").astype(np.float64)
        power = float(np.mean(samples * samples)) / 32768.0**2 if samples.size else 0.0
        return 10.0 * float(np.log10(max(power, 1e-12)))


@runtime_checkable
class AudioSource(Protocol):
    """Frames of ``frame_ms`` of 16 kHz mono int16 audio, until the source ends."""

    frame_ms: int

    async def __aenter__(self) -> Self: ...

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...

    def __aiter__(self) -> AsyncIterator[AudioFrame]: ...


def check_frame_ms(frame_ms: int) -> int:
    from babi.errors import AudioError

    if frame_ms not in VALID_FRAME_MS:
        raise AudioError(f"frame_ms must be one of {VALID_FRAME_MS} (what the VAD accepts), got {frame_ms}")
    return frame_ms


class Framer:
    """Cuts a byte stream of arbitrary chunk sizes into exact frames, counting position."""

    def __init__(self, frame_ms: int) -> None:
        self.frame_ms = frame_ms
        self.size = frame_bytes(frame_ms)
        self._buf = bytearray()
        self.samples = 0

    def push(self, data: bytes) -> list[bytes]:
        self._buf += data
        frames = []
        while len(self._buf) >= self.size:
            frames.append(bytes(self._buf[: self.size]))
            del self._buf[: self.size]
        self.samples += len(frames) * self.size // SAMPLE_WIDTH
        return frames

    def flush(self) -> bytes | None:
        """The remainder padded with silence to a whole frame, or None if there is none."""
        if len(self._buf) < SAMPLE_WIDTH:
            self._buf.clear()
            return None
        usable = len(self._buf) - len(self._buf) % SAMPLE_WIDTH
        frame = bytes(self._buf[:usable]) + b"\0" * (self.size - usable)
        self._buf.clear()
        self.samples += self.size // SAMPLE_WIDTH
        return frame

    @property
    def pos(self) -> float:
        return self.samples / SAMPLE_RATE


class Pacer:
    """Releases frames no earlier than the moment their last sample would be captured live."""

    def __init__(self, realtime: bool) -> None:
        self.realtime = realtime
        self._t0: float | None = None

    async def wait(self, pos: float) -> float:
        loop = asyncio.get_running_loop()
        if not self.realtime:
            await asyncio.sleep(0)
            return loop.time()
        if self._t0 is None:
            self._t0 = loop.time()
        deadline = self._t0 + pos
        delay = deadline - loop.time()
        if delay > 0:
            await asyncio.sleep(delay)
        # The capture time, not the (possibly later) delivery time: a consumer that
        # falls behind must show up as latency, as it would on a live microphone.
        return deadline


def to_float_mono(samples: np.ndarray, channels: int) -> np.ndarray:
    """Float or int samples, interleaved, to a float32 mono signal in [-1, 1]."""
    x = samples
    if x.dtype.kind in "iu":
        info = np.iinfo(x.dtype)
        offset = (int(info.max) + int(info.min) + 1) / 2
        x = (x.astype(np.float32) - offset) / (float(info.max) - offset + 1)
    x = x.astype(np.float32, copy=False)
    if channels > 1:
        usable = len(x) - len(x) % channels
        x = x[:usable].reshape(-1, channels).mean(axis=1)
    return x


def float_to_pcm16(x: np.ndarray) -> bytes:
    pcm: bytes = (np.clip(x, -1.0, 1.0) * 32767.0).astype("<i2").tobytes()
    return pcm
