"""The microphone as an audio source, through sounddevice (PortAudio).

PortAudio calls back on its own thread; frames cross into the loop with
``call_soon_threadsafe`` and wait in a bounded queue. If the loop falls more than
``max_queued_s`` behind, new audio is dropped (and counted) rather than letting
latency and memory grow without bound; dropping the newest rather than the oldest
keeps what is queued contiguous, so an utterance in progress is not cut in the middle.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import AsyncIterator
from types import ModuleType, TracebackType
from typing import Any, Self

import numpy as np
import soxr

from babi.errors import AudioError
from babi.voice.capture.source import (
    SAMPLE_RATE,
    AudioFrame,
    Framer,
    check_frame_ms,
    float_to_pcm16,
    to_float_mono,
)

log = logging.getLogger(__name__)

_END = object()


def import_sounddevice() -> ModuleType:
    try:
        import sounddevice
    except OSError as exc:
        raise AudioError(
            f"cannot use the microphone: {exc}; install PortAudio "
            "(Debian/Ubuntu: apt install libportaudio2, Fedora: dnf install portaudio)"
        ) from exc
    except ImportError as exc:
        raise AudioError(
            "cannot use the microphone: the sounddevice package is missing (pip install sounddevice)"
        ) from exc
    module: ModuleType = sounddevice
    return module


def refresh_devices() -> None:
    """Make PortAudio list the devices again (it reads them once, at initialization): the way
    sounddevice's maintainer gives for a device plugged in later (python-sounddevice#125).
    Only while no stream of ours is open; a missing PortAudio is left to the next open."""
    try:
        sd = import_sounddevice()
        sd._terminate()
        sd._initialize()
    except (AudioError, OSError, AttributeError) as exc:
        log.debug("cannot refresh the device list: %s", exc)
    except Exception as exc:  # sounddevice.PortAudioError
        log.debug("cannot refresh the device list: %s", exc)


def input_devices(sd: ModuleType) -> list[str]:
    names = []
    for index, dev in enumerate(sd.query_devices()):
        if dev.get("max_input_channels", 0) > 0:
            names.append(f"{index}: {dev['name']} ({int(dev['default_samplerate'])} Hz)")
    return names


class MicrophoneSource:
    """Live capture from `device` (an index, a name or a substring; None for the default)."""

    def __init__(
        self,
        device: int | str | None = None,
        *,
        frame_ms: int = 30,
        max_queued_s: float = 5.0,
    ) -> None:
        self.device = device
        self.frame_ms = check_frame_ms(frame_ms)
        self.overruns = 0
        self.dropped_frames = 0
        self._max_frames = max(1, int(max_queued_s * 1000 / frame_ms))
        self._queue: asyncio.Queue[Any] | None = None
        self._stream: Any = None
        self._rate = SAMPLE_RATE

    def _open_settings(self, sd: ModuleType) -> int:
        try:
            info = sd.query_devices(self.device, "input")
        except (ValueError, sd.PortAudioError) as exc:
            found = input_devices(sd)
            listing = "; ".join(found) if found else "none (no sound card or capture device)"
            wanted = "(the system default)" if self.device is None else repr(self.device)
            raise AudioError(f"no input device {wanted}: {exc}. Input devices: {listing}") from None
        try:
            sd.check_input_settings(self.device, channels=1, dtype="int16", samplerate=SAMPLE_RATE)
            return SAMPLE_RATE
        except Exception:
            rate = int(info["default_samplerate"])
            log.info("device %r cannot capture at %d Hz, resampling from %d Hz", info["name"], SAMPLE_RATE, rate)
            return rate

    async def __aenter__(self) -> Self:
        sd = import_sounddevice()
        self._rate = self._open_settings(sd)
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue[Any] = asyncio.Queue()
        self._queue = queue

        def deliver(item: Any) -> None:
            if queue.qsize() >= self._max_frames:
                self.dropped_frames += 1
                return
            queue.put_nowait(item)

        def callback(indata: Any, frames: int, time_info: Any, status: Any) -> None:
            if status.input_overflow:
                self.overruns += 1
            try:
                loop.call_soon_threadsafe(deliver, (bytes(indata), time.monotonic()))
            except RuntimeError:
                pass

        def finished() -> None:
            try:
                loop.call_soon_threadsafe(queue.put_nowait, _END)
            except RuntimeError:
                pass

        blocksize = self._rate * self.frame_ms // 1000
        try:
            self._stream = sd.RawInputStream(
                samplerate=self._rate,
                blocksize=blocksize,
                device=self.device,
                channels=1,
                dtype="int16",
                callback=callback,
                finished_callback=finished,
            )
            self._stream.start()
        except sd.PortAudioError as exc:
            self._stream = None
            raise AudioError(f"cannot open input device {self.device!r}: {exc}") from exc
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            await asyncio.to_thread(stream.close)
        if self.dropped_frames or self.overruns:
            log.warning("microphone: %d frames dropped, %d overruns", self.dropped_frames, self.overruns)

    async def __aiter__(self) -> AsyncIterator[AudioFrame]:
        if self._queue is None:
            raise AudioError("the microphone source is not open (use `async with`)")
        framer = Framer(self.frame_ms)
        resampler = None
        if self._rate != SAMPLE_RATE:
            resampler = soxr.ResampleStream(self._rate, SAMPLE_RATE, 1, dtype="float32")
        offset = asyncio.get_running_loop().time() - time.monotonic()
        while True:
            item = await self._queue.get()
            if item is _END:
                return
            data, captured = item
            if resampler is not None:
                data = float_to_pcm16(resampler.resample_chunk(to_float_mono(np.frombuffer(data, "<i2"), 1)))
            frames = framer.push(data)
            step = self.frame_ms / 1000
            base = framer.pos - len(frames) * step
            for i, frame in enumerate(frames):
                yield AudioFrame(frame, base + (i + 1) * step, captured + offset)
