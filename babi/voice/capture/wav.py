"""WAV files as an audio source, converted to 16 kHz mono with a real resampler (soxr)."""

from __future__ import annotations

import os
import stat
import wave
from collections.abc import AsyncIterator
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
import soxr

from babi.errors import AudioError
from babi.voice.capture.source import (
    SAMPLE_RATE,
    AudioFrame,
    Framer,
    Pacer,
    check_frame_ms,
    float_to_pcm16,
    to_float_mono,
)

_DTYPES: dict[int, np.dtype[Any]] = {1: np.dtype(np.uint8), 2: np.dtype("<i2"), 4: np.dtype("<i4")}


def _decode(raw: bytes, width: int) -> np.ndarray:
    if width == 3:
        b = np.frombuffer(raw[: len(raw) - len(raw) % 3], dtype=np.uint8).reshape(-1, 3)
        x = b[:, 0].astype(np.int32) | (b[:, 1].astype(np.int32) << 8) | (b[:, 2].astype(np.int32) << 16)
        x = np.where(x >= 1 << 23, x - (1 << 24), x)
        return x.astype(np.float32) / float(1 << 23)
    dtype = _DTYPES.get(width)
    if dtype is None:
        raise AudioError(f"unsupported WAV sample width {width * 8} bits")
    samples: np.ndarray = np.frombuffer(raw[: len(raw) - len(raw) % width], dtype=dtype)
    return samples


MAX_PROBE_S = 3600.0


def probe_wav(path: Path, *, max_s: float = MAX_PROBE_S) -> float:
    """The length in seconds of the WAV file at `path`, read as a request from another user
    would be served: blocking (run it on a thread), one answer for "missing" and "not
    readable" alike (so a request cannot map which files exist), never hanging on a FIFO."""
    unreadable = AudioError(f"cannot read {path} on the daemon's host: it does not exist or the daemon may not read it")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        raise unreadable from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise unreadable
    with os.fdopen(fd, "rb") as file:
        try:
            with wave.open(file, "rb") as w:
                rate, frames, channels = w.getframerate(), w.getnframes(), w.getnchannels()
        except (wave.Error, EOFError) as exc:
            raise AudioError(f"{path} is not a PCM WAV file babi can read: {exc}") from None
        except OSError:
            raise unreadable from None
    if rate <= 0 or channels <= 0:
        raise AudioError(f"{path}: bad WAV header (rate {rate}, channels {channels})")
    seconds = frames / rate
    if seconds > max_s:
        raise AudioError(f"{path} holds {seconds:.0f} s of audio; at most {max_s:.0f} s are listened to")
    return seconds


def read_wav_16k(path: str | Path) -> bytes:
    """The whole file as 16 kHz mono int16 PCM, whatever its rate, width and channels."""
    path = Path(path)
    try:
        with wave.open(str(path), "rb") as w:
            rate, width, channels = w.getframerate(), w.getsampwidth(), w.getnchannels()
            raw = w.readframes(w.getnframes())
    except FileNotFoundError:
        raise AudioError(f"WAV file {path} does not exist") from None
    except (wave.Error, EOFError) as exc:
        raise AudioError(f"{path} is not a PCM WAV file babi can read: {exc}") from exc
    if rate <= 0 or channels <= 0:
        raise AudioError(f"{path}: bad WAV header (rate {rate}, channels {channels})")
    try:
        mono = to_float_mono(_decode(raw, width), channels)
    except AudioError as exc:
        raise AudioError(f"{path}: {exc}") from None
    if rate != SAMPLE_RATE and len(mono):
        mono = soxr.resample(mono, rate, SAMPLE_RATE, quality="HQ")
    return float_to_pcm16(mono)


class WavFileSource:
    """A WAV file played as if it were being captured: in real time unless `realtime` is off."""

    def __init__(self, path: str | Path, *, frame_ms: int = 30, realtime: bool = True) -> None:
        self.path = Path(path)
        self.frame_ms = check_frame_ms(frame_ms)
        self.realtime = realtime
        self._pcm: bytes | None = None

    async def __aenter__(self) -> Self:
        self._pcm = read_wav_16k(self.path)
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._pcm = None

    @property
    def duration(self) -> float:
        if self._pcm is None:
            raise AudioError("the WAV source is not open (use `async with`)")
        return len(self._pcm) / (2 * SAMPLE_RATE)

    async def __aiter__(self) -> AsyncIterator[AudioFrame]:
        if self._pcm is None:
            raise AudioError("the WAV source is not open (use `async with`)")
        async for frame in iterate_pcm(self._pcm, self.frame_ms, self.realtime):
            yield frame


async def iterate_pcm(pcm: bytes, frame_ms: int, realtime: bool) -> AsyncIterator[AudioFrame]:
    framer = Framer(frame_ms)
    pacer = Pacer(realtime)
    frames = framer.push(pcm)
    tail = framer.flush()
    if tail is not None:
        frames.append(tail)
    size = framer.size
    for i, frame in enumerate(frames):
        pos = (i + 1) * size / (2 * SAMPLE_RATE)
        t = await pacer.wait(pos)
        yield AudioFrame(frame, pos, t)
