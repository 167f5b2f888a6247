"""A Wyoming wake word service (openWakeWord, microWakeWord) as one of babi's detectors.

One long connection: ``detect`` with the model name, ``audio-start``, then every frame as
an ``audio-chunk`` stamped with its stream position in ms, which the service echoes in its
``detection``. openWakeWord reports a model once per ``audio-start``, so the detector sends
a fresh ``audio-start`` after each detection to listen for the next one.

The audio must arrive at about real time: openWakeWord keeps a short ring buffer that a
faster stream overwrites before its model thread reads it (measured here: an espeak-ng
"hey jarvis" sent unpaced was never detected, the same clip paced at real time was, in
6 of 6 voices and rates). The microphone is paced by nature.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Sequence
from types import TracebackType
from typing import Self

from wyoming.audio import AudioChunk, AudioStart, AudioStop
from wyoming.client import AsyncClient
from wyoming.error import Error
from wyoming.wake import Detect, Detection

from babi.errors import ServiceError
from babi.voice.capture.source import SAMPLE_RATE
from babi.voice.wake import WakeDetection
from babi.wyoming.asr_client import _client

log = logging.getLogger(__name__)


class WyomingWakeDetector:
    name = "wyoming"

    def __init__(self, uri: str, names: Sequence[str], *, timeout_s: float = 2.0) -> None:
        self.uri = uri
        self.names = list(names)
        self.timeout_s = timeout_s
        self._client: AsyncClient | None = None
        self._reader: asyncio.Task[None] | None = None
        self._found: list[WakeDetection] = []
        self._error: ServiceError | None = None
        self._rearm = False
        self._pos = 0.0

    async def __aenter__(self) -> Self:
        self._error = None
        self._found = []
        client = _client(self.uri, self.timeout_s)
        try:
            async with asyncio.timeout(self.timeout_s):
                await client.connect()
                await client.write_event(Detect(names=self.names).event())
                await client.write_event(AudioStart(rate=SAMPLE_RATE, width=2, channels=1, timestamp=0).event())
        except (OSError, TimeoutError) as exc:
            with contextlib.suppress(Exception):
                await client.disconnect()
            why = f"no answer within {self.timeout_s:g} s" if isinstance(exc, TimeoutError) else str(exc)
            raise ServiceError(f"Wyoming wake word service {self.uri} unreachable: {why}") from None
        self._client = client
        self._reader = asyncio.create_task(self._read(client), name="babi-wyoming-wake-read")
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        client, self._client = self._client, None
        reader, self._reader = self._reader, None
        if client is not None and self._error is None:
            with contextlib.suppress(Exception):
                async with asyncio.timeout(1.0):
                    await client.write_event(AudioStop().event())
        if reader is not None:
            reader.cancel()
            await asyncio.wait({reader})
        if client is not None:
            with contextlib.suppress(Exception):
                await client.disconnect()

    async def process(self, pcm: bytes, pos: float) -> list[WakeDetection]:
        if self._error is not None:
            raise self._error
        client = self._client
        if client is None:
            raise ServiceError(f"Wyoming wake word service {self.uri}: not connected")
        self._pos = pos
        start_ms = max(0, round((pos - len(pcm) / (2 * SAMPLE_RATE)) * 1000))
        try:
            async with asyncio.timeout(self.timeout_s):
                if self._rearm:
                    self._rearm = False
                    await client.write_event(
                        AudioStart(rate=SAMPLE_RATE, width=2, channels=1, timestamp=start_ms).event()
                    )
                chunk = AudioChunk(rate=SAMPLE_RATE, width=2, channels=1, audio=pcm, timestamp=start_ms)
                await client.write_event(chunk.event())
        except (OSError, TimeoutError) as exc:
            why = f"no progress within {self.timeout_s:g} s" if isinstance(exc, TimeoutError) else str(exc)
            self._error = ServiceError(f"Wyoming wake word service {self.uri}: sending audio failed: {why}")
            raise self._error from None
        found, self._found = self._found, []
        return found

    async def _read(self, client: AsyncClient) -> None:
        try:
            while True:
                event = await client.read_event()
                if event is None:
                    self._error = ServiceError(f"Wyoming wake word service {self.uri} closed the connection")
                    return
                if Detection.is_type(event.type):
                    detection = Detection.from_event(event)
                    # The service echoes a chunk's timestamp (or, for a chunk stamped 0,
                    # its own clock): never later than what was sent.
                    pos = min((detection.timestamp or 0) / 1000, self._pos)
                    self._found.append(WakeDetection(detection.name or self.names[0], pos, self.name))
                    self._rearm = True
                elif Error.is_type(event.type):
                    self._error = ServiceError(
                        f"Wyoming wake word service {self.uri} said: {Error.from_event(event).text}"
                    )
                    return
        except (OSError, asyncio.IncompleteReadError, ValueError) as exc:
            self._error = ServiceError(f"Wyoming wake word service {self.uri}: reading failed: {exc}")
