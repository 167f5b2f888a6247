"""The body's form - closed, open or transforming - from its joints, for bodies that say and
bodies that do not.

A designed emotion motion swings the joints out of their open end stops and back into them
(`babi.design.genes`), so it may only start in the open form; from closed it would leave the
body half open. The emulator reports its joint angles. A real chip reports nothing (thesis
3.4.3: six-character commands, no replies), so `ShadowBody` runs an emulator of the same
calibration fed with every code babi sends (`CodeSent` on the bus), at the time it was sent:
the joints as babi has driven them. A body that starts in another form than closed, or whose
motors slip, fools the shadow; that is the price of a chip that cannot answer.

"Open" allows a small tolerance: codes arrive a few milliseconds late on a loaded host or a
radio link, so the open motion's three 300 ms pulses (thesis Fig. 35) can end a degree short
of the stop.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping
from typing import Any

from babi.events import CodeSent, Event, EventBus
from firmware_emulator.body import BodyParams
from firmware_emulator.emulator import Emulator

OPEN_TOLERANCE_DEG = 2.0
_PARAMS = BodyParams()


def form_of(state: Mapping[str, Any], *, tolerance_deg: float = OPEN_TOLERANCE_DEG) -> str:
    """``"open"``, ``"closed"`` or ``"transforming"`` from ``lower_joint_deg``/``upper_joint_deg``."""
    lower = float(state["lower_joint_deg"])
    upper = float(state["upper_joint_deg"])
    joints = ((lower, _PARAMS.lower_joint), (upper, _PARAMS.upper_joint))
    if all(abs(value - spec.maximum) <= tolerance_deg for value, spec in joints):
        return "open"
    if all(abs(value - spec.minimum) <= tolerance_deg for value, spec in joints):
        return "closed"
    return "transforming"


class ShadowBody:
    """An emulator driven by the codes babi sends, standing in for a body that cannot report."""

    def __init__(self, bus: EventBus, *, clock: Callable[[], float] | None = None) -> None:
        self._clock = clock
        self._t0: float | None = None
        self.emulator = Emulator(watchdog_s=0.0)
        self._unsubscribe = bus.add_listener(self._on_code, CodeSent)

    def _now(self, t: float) -> float:
        if self._t0 is None:
            self._t0 = t
        return t - self._t0

    def _on_code(self, event: Event) -> None:
        assert isinstance(event, CodeSent)
        self.emulator.feed(bytes(event.code), self._now(event.t))

    def state(self) -> dict[str, Any]:
        clock = self._clock or asyncio.get_running_loop().time
        self.emulator.advance(self._now(clock()))
        return self.emulator.state()

    def close(self) -> None:
        self._unsubscribe()
