"""Transports carry validated motor codes to the chip.

A transport is anything with the `Transport` shape: the serial line, BLE, the in-process
emulator, or one a plugin supplies. Only `MotorCode` objects go in, so nothing that failed
validation can reach the wire.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

from babi.protocol import MotorCode

LostCallback = Callable[[BaseException | None], None]


@runtime_checkable
class Transport(Protocol):
    """The seam between the scheduler and the body.

    `send` raises `babi.errors.TransportError` (or its `LinkLostError`) when the code could
    not be written; `on_lost` is called once, from the event loop, when an open link goes
    away on its own (EOF, disconnect), so the scheduler can abort at once instead of at the
    next write.
    """

    @property
    def name(self) -> str:
        """Human-readable description for logs and `babi status` (``serial:/dev/ttyUSB0``)."""
        ...

    @property
    def is_connected(self) -> bool: ...

    async def open(self) -> None:
        """Connect; raises `TransportError` naming what is unreachable."""
        ...

    async def send(self, code: MotorCode) -> None: ...

    async def close(self) -> None:
        """Disconnect; safe to call twice or on a transport that never opened."""
        ...

    def set_lost_callback(self, callback: LostCallback | None) -> None: ...


def ensure_code(code: object) -> bytes:
    """The bytes for `code`, refusing anything that is not a `MotorCode`.

    Transports call this so even a caller that bypasses the type checker cannot put an
    unvalidated string on the wire.
    """
    if not isinstance(code, MotorCode):
        raise TypeError(f"transports only send MotorCode objects, got {type(code).__name__}: {code!r}")
    return bytes(code)
