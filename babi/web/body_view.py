"""The body state the live view draws: the emulator's own, or a shadow model of a real body.

With the in-process emulator the view reads the emulated body itself. With a real body
(serial, BLE, a plugin's transport) babi cannot measure the pose, so it runs a shadow: an
in-process emulator fed every code the scheduler sent (keepalives and stops included), at
the loop time it was sent. That is dead reckoning with the emulator's calibration
(docs/emulator.md): it follows the codes exactly, but not wheel slip, obstacles or a body
that was not closed when babi started.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

from babi.events import CodeSent, Event, EventBus
from babi.transport.emulator import EmulatorTransport
from firmware_emulator.body import BodyParams
from firmware_emulator.emulator import Emulator

TRAIL_POINTS = 1500
"""Path points sent to a page that connects mid-way, evenly thinned from the whole path."""


class BodyView(Protocol):
    source: str
    """``emulator`` or ``shadow``."""

    def state(self) -> dict[str, Any]: ...

    def trail(self) -> list[tuple[float, float, float, float]]: ...

    def params(self) -> dict[str, float]: ...

    def close(self) -> None: ...


class _EmulatorView:
    def __init__(self, emulator: Emulator, now: Callable[[], float]) -> None:
        self.emulator = emulator
        self._now = now

    def state(self) -> dict[str, Any]:
        self.emulator.advance(self._now())
        return self.emulator.state()

    def trail(self) -> list[tuple[float, float, float, float]]:
        points = self.emulator.trajectory
        step = max(1, len(points) // TRAIL_POINTS)
        thinned = points[::step]
        if points and thinned[-1] is not points[-1]:
            thinned.append(points[-1])
        return thinned

    def params(self) -> dict[str, float]:
        return body_params(self.emulator.body.params)

    def close(self) -> None:
        pass


class EmulatedBodyView(_EmulatorView):
    """The in-process emulator that is the body."""

    source = "emulator"

    def __init__(self, transport: EmulatorTransport) -> None:
        super().__init__(transport.emulator, transport.now)


class ShadowBodyView(_EmulatorView):
    """An emulator that hears what the real body hears."""

    source = "shadow"

    def __init__(self, bus: EventBus, *, watchdog_s: float = 2.0, params: BodyParams | None = None) -> None:
        loop = asyncio.get_running_loop()
        self._t0 = loop.time()
        super().__init__(Emulator(watchdog_s=watchdog_s, params=params), lambda: loop.time() - self._t0)
        self._unsubscribe = bus.add_listener(self._on_code, CodeSent)

    def _on_code(self, event: Event) -> None:
        assert isinstance(event, CodeSent)
        self.emulator.feed(bytes(event.code), event.t - self._t0)

    def close(self) -> None:
        self._unsubscribe()


def body_view(transport: object, bus: EventBus, *, watchdog_s: float) -> BodyView:
    if isinstance(transport, EmulatorTransport):
        return EmulatedBodyView(transport)
    return ShadowBodyView(bus, watchdog_s=watchdog_s)


def body_params(params: BodyParams) -> dict[str, float]:
    """The dimensions a page needs to draw the body (millimetres, degrees)."""
    return {
        f.name: getattr(params, f.name)
        for f in dataclasses.fields(params)
        if isinstance(getattr(params, f.name), float)
    } | {
        "upper_joint_max_deg": params.upper_joint.maximum,
        "lower_joint_max_deg": params.lower_joint.maximum,
    }
