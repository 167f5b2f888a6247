"""The motor-control chip's byte parser (thesis 3.3, 3.4.3; SPEC 3).

The real chip reads a byte stream (BLE or serial) and acts on six-byte frames ending in
``+``. It has no framing beyond the terminator, so it resynchronises on ``+``: a chunk
that ends in ``+`` but is not a valid code is discarded whole. The parser here is a pure,
clock-free state machine fed byte chunks, so a frame split over two reads parses the same
as one read, and every byte that came in is accounted for (a frame, a discarded run,
skipped whitespace, or still pending).
"""

from __future__ import annotations

from dataclasses import dataclass

from babi.errors import ProtocolError
from babi.protocol import CODE_LENGTH, TERMINATOR, MotorCode

MAX_RUN = 64
"""Longest run without ``+`` the chip buffers; one byte more and the run is discarded."""

WHITESPACE = frozenset(b" \r\n")
"""Skipped silently between frames, so ``echo 00002+ > /dev/pts/N`` works."""

_PLUS = ord(TERMINATOR)


@dataclass(frozen=True, slots=True)
class Frame:
    """A valid code the chip accepted at time `t`."""

    t: float
    code: MotorCode


@dataclass(frozen=True, slots=True)
class Garbage:
    """A discarded run of bytes (ends in ``+`` unless it overflowed the buffer)."""

    t: float
    data: bytes


ChipEvent = Frame | Garbage


class Chip:
    """Splits a byte stream into frames and discarded runs.

    After an overflow the chip is still inside the bad run, so the bytes up to the next
    ``+`` are discarded too (as a further run), even if they happen to end in a valid
    code: that is what "discard up to the next +" means on a real chip.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._resyncing = False
        self.frame_count = 0
        self.garbage_count = 0
        self.whitespace_skipped = 0

    @property
    def pending(self) -> bytes:
        """Bytes received but not yet part of a frame or a discarded run."""
        return bytes(self._buffer)

    def feed(self, data: bytes, t: float) -> list[ChipEvent]:
        events: list[ChipEvent] = []
        buffer = self._buffer
        for byte in data:
            if not buffer and not self._resyncing and byte in WHITESPACE:
                self.whitespace_skipped += 1
                continue
            buffer.append(byte)
            if byte == _PLUS:
                events.append(self._end_run(bytes(buffer), t))
                buffer.clear()
                self._resyncing = False
            elif len(buffer) > MAX_RUN:
                events.append(self._discard(bytes(buffer), t))
                buffer.clear()
                self._resyncing = True
        return events

    def flush(self, t: float) -> list[Garbage]:
        """End of input (port closed for good): pending bytes become a discarded run, so
        an unfinished frame is reported, not silently dropped."""
        self._resyncing = False
        if not self._buffer:
            return []
        run = bytes(self._buffer)
        self._buffer.clear()
        return [self._discard(run, t)]

    def _end_run(self, run: bytes, t: float) -> ChipEvent:
        if not self._resyncing and len(run) == CODE_LENGTH:
            try:
                code = MotorCode.parse(run)
            except ProtocolError:
                pass
            else:
                self.frame_count += 1
                return Frame(t, code)
        return self._discard(run, t)

    def _discard(self, run: bytes, t: float) -> Garbage:
        self.garbage_count += 1
        return Garbage(t, run)
