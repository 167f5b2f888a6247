"""The body's form - closed, open or transforming - for the parts that may only move it when open.

A designed emotion motion swings the joints out of their open end stops and back into them
(`babi.design.genes`), so it may only start in the open form: from closed it would leave the
body half open. The chip reports nothing (thesis 3.4.3: six-character commands, no replies),
so babi knows the form from the transform motions it finished (`BodyPosture`); the emulator
also reports its joint angles (`form_of`).

"Open" by the angles allows a small tolerance: codes arrive a few milliseconds late on a
loaded host or a radio link, so the open motion's three 300 ms pulses (thesis Fig. 35) can
end a degree short of the stop.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from babi.events import EventBus, MotionAborted, MotionFinished
from firmware_emulator.body import BodyParams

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


class BodyPosture:
    """Open or closed, by the last transform motion that ran to its end.

    The body starts closed (thesis 4.2: "at the beginning, BaBi is a rectangular box").
    An aborted open or close leaves it half way: neither open nor closed, so nothing
    plays on it until a transform finishes.
    """

    def __init__(self, bus: EventBus, *, opens: Sequence[str] = ("open",), closes: Sequence[str] = ("close",)) -> None:
        self.opens = set(opens)
        self.closes = set(closes)
        self.state = "closed"
        self._unsubscribe = bus.add_listener(self._on_event, MotionFinished, MotionAborted)

    @property
    def is_open(self) -> bool:
        return self.state == "open"

    def _on_event(self, event: object) -> None:
        motion = getattr(event, "motion", None)
        if motion not in self.opens and motion not in self.closes:
            return
        if isinstance(event, MotionAborted):
            self.state = "unknown"
        else:
            self.state = "open" if motion in self.opens else "closed"

    def close(self) -> None:
        self._unsubscribe()
