"""The in-process emulator as a transport: the body runs in the daemon's own loop.

The emulator is simulated lazily up to the loop time of each code, so under a virtual
clock (tests) seconds of motion take milliseconds, and under the real clock it behaves
like the body behind a serial line with zero latency.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from babi.errors import LinkLostError, TransportError
from babi.protocol import MotorCode
from babi.transport import LostCallback, ensure_code
from firmware_emulator.emulator import Emulator


class EmulatorTransport:
    def __init__(self, emulator: Emulator | None = None, *, clock: Callable[[], float] | None = None) -> None:
        self.emulator = emulator or Emulator()
        self._clock = clock
        self._t0: float | None = None
        self._connected = False
        self._lost: LostCallback | None = None
        self._refuse = 0

    @property
    def name(self) -> str:
        return "emulator"

    @property
    def is_connected(self) -> bool:
        return self._connected

    def now(self) -> float:
        """Emulator time for the current loop time (seconds since `open`, plus its start)."""
        clock = self._clock or asyncio.get_running_loop().time
        if self._t0 is None:
            self._t0 = clock() - self.emulator.time
        return clock() - self._t0

    async def open(self) -> None:
        if self._refuse > 0:
            self._refuse -= 1
            raise TransportError("the emulator refused the connection (fault injection)")
        self.now()
        self._connected = True

    async def send(self, code: MotorCode) -> None:
        data = ensure_code(code)
        if not self._connected:
            raise LinkLostError("the emulator link is closed")
        self.emulator.feed(data, self.now())

    async def close(self) -> None:
        self._connected = False

    def set_lost_callback(self, callback: LostCallback | None) -> None:
        self._lost = callback

    def drop(self, exc: BaseException | None = None) -> None:
        """Simulate a link loss (fault-injection tests): the next send fails, observers hear."""
        self._connected = False
        if self._lost is not None:
            self._lost(exc)

    def refuse(self, attempts: int) -> None:
        """Make the next `attempts` opens fail, like a body that is switched off for a while."""
        self._refuse = attempts

    def state(self) -> dict[str, object]:
        """The body's state now (advances the simulation to the current loop time)."""
        self.emulator.advance(self.now())
        return self.emulator.state()
