"""Raw PCM sources: an in-memory buffer, and a byte stream such as stdin (``arecord | babi``)."""

from __future__ import annotations

import asyncio
import os
import stat
import sys
from collections.abc import AsyncIterator
from types import TracebackType
from typing import BinaryIO, Self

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
from babi.voice.capture.wav import iterate_pcm

_READ_SIZE = 4096


class PcmBufferSource:
    """16 kHz mono int16 PCM already in memory (synthesized speech, tests, benchmarks)."""

    def __init__(self, pcm: bytes, *, frame_ms: int = 30, realtime: bool = False) -> None:
        if len(pcm) % 2:
            raise AudioError(f"int16 PCM must have an even byte count, got {len(pcm)}")
        self.pcm = pcm
        self.frame_ms = check_frame_ms(frame_ms)
        self.realtime = realtime

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        return None

    async def __aiter__(self) -> AsyncIterator[AudioFrame]:
        async for frame in iterate_pcm(self.pcm, self.frame_ms, self.realtime):
            yield frame


class RawPcmSource:
    """Signed 16-bit little-endian PCM from a byte stream (default: stdin).

    Pipes, FIFOs and terminals are read through the event loop, so a silent producer
    never blocks it and cancellation is immediate; regular files are read directly.
    Input at another rate or channel count is mixed down and resampled with soxr.
    """

    def __init__(
        self,
        stream: BinaryIO | None = None,
        *,
        sample_rate: int = SAMPLE_RATE,
        channels: int = 1,
        frame_ms: int = 30,
        realtime: bool = False,
    ) -> None:
        if sample_rate <= 0 or channels <= 0:
            raise AudioError(f"raw PCM needs a positive rate and channel count, got {sample_rate} Hz x {channels}")
        self.stream = stream if stream is not None else sys.stdin.buffer
        self.sample_rate = sample_rate
        self.channels = channels
        self.frame_ms = check_frame_ms(frame_ms)
        self.realtime = realtime
        self._reader: asyncio.StreamReader | None = None
        self._transport: asyncio.ReadTransport | None = None

    async def __aenter__(self) -> Self:
        mode = os.fstat(self.stream.fileno()).st_mode
        if stat.S_ISFIFO(mode) or stat.S_ISCHR(mode) or stat.S_ISSOCK(mode):
            loop = asyncio.get_running_loop()
            reader = asyncio.StreamReader()
            self._transport, _ = await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), self.stream)
            self._reader = reader
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        self._reader = None

    async def _read(self) -> bytes:
        if self._reader is not None:
            return await self._reader.read(_READ_SIZE)
        await asyncio.sleep(0)
        return self.stream.read(_READ_SIZE)

    async def __aiter__(self) -> AsyncIterator[AudioFrame]:
        framer = Framer(self.frame_ms)
        pacer = Pacer(self.realtime)
        block = 2 * self.channels
        resampler = None
        if self.sample_rate != SAMPLE_RATE:
            resampler = soxr.ResampleStream(self.sample_rate, SAMPLE_RATE, 1, dtype="float32")
        carry = b""
        while True:
            data = await self._read()
            last = not data
            data = carry + data
            usable = len(data) - len(data) % block
            carry, data = data[usable:], data[:usable]
            if self.channels != 1 or resampler is not None:
                x = to_float_mono(np.frombuffer(data, dtype="<i2"), self.channels)
                if resampler is not None:
                    x = resampler.resample_chunk(x, last=last)
                data = float_to_pcm16(x)
            frames = framer.push(data)
            if last:
                tail = framer.flush()
                if tail is not None:
                    frames.append(tail)
            done = framer.samples / SAMPLE_RATE - len(frames) * framer.size / (2 * SAMPLE_RATE)
            for i, frame in enumerate(frames):
                pos = done + (i + 1) * framer.size / (2 * SAMPLE_RATE)
                t = await pacer.wait(pos)
                yield AudioFrame(frame, pos, t)
            if last:
                return
