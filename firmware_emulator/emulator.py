"""The emulated robot: chip parser + body + watchdog + frame log on an explicit clock.

Nothing here reads a clock. Callers say what time it is (`feed(data, t)`, `advance(t)`),
so the same object runs in virtual time inside a test (thousands of simulated seconds per
second) and in real time behind a pty, where the server passes ``time.monotonic()``.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from babi.errors import ConfigError
from babi.history import History
from babi.protocol import STOP, MotorCode
from firmware_emulator.body import Body, BodyParams
from firmware_emulator.chip import Chip, ChipEvent, Frame, Garbage
from firmware_emulator.framelog import FrameLog

log = logging.getLogger(__name__)

TRAIL_HZ = 50.0
"""Pose samples per simulated second kept for the trajectory picture."""

TRAIL_MAX = 500_000
"""Pose samples kept by default (the newest: 2.8 hours at `TRAIL_HZ`)."""

FRAMES_MAX = 10_000
"""Frames (and watchdog trips) kept: what a test or a status page looks at, not a log
(the frame log on disk is the full record)."""


class Emulator:
    """One robot. Motor states follow the last valid frame; the watchdog stops motors that
    have heard no frame for `watchdog_s` (0 disables), as a real chip must when the host
    dies mid-motion."""

    def __init__(
        self,
        *,
        watchdog_s: float = 2.0,
        log: FrameLog | None = None,
        start_time: float = 0.0,
        step_hz: float = 500.0,
        params: BodyParams | None = None,
        trail_max: int = TRAIL_MAX,
        frames_max: int = FRAMES_MAX,
    ) -> None:
        if not math.isfinite(watchdog_s) or watchdog_s < 0:
            raise ConfigError(f"emulator watchdog_s must be >= 0 (0 disables it), got {watchdog_s!r}")
        if not math.isfinite(step_hz) or step_hz <= 0:
            raise ConfigError(f"emulator step_hz must be > 0, got {step_hz!r}")
        self.watchdog_s = watchdog_s
        self.log = log
        self.start_time = start_time
        self.time = start_time
        self.dt = 1.0 / step_hz
        self.chip = Chip()
        self.body = Body(params)
        self.motors: MotorCode = STOP
        self.frames: History[tuple[float, MotorCode]] = History(maxlen=frames_max)
        self.watchdog_trips: History[float] = History(maxlen=frames_max)
        self.trajectory: History[tuple[float, float, float, float]] = History(maxlen=trail_max)
        self._last_frame_time = start_time
        self._trail_every = 1.0 / TRAIL_HZ
        self._next_sample = start_time
        self._sample()

    @property
    def frame_count(self) -> int:
        return self.chip.frame_count

    @property
    def malformed_count(self) -> int:
        return self.chip.garbage_count

    @property
    def watchdog_deadline(self) -> float | None:
        """When the watchdog will stop the motors if no frame comes, or None."""
        if self.watchdog_s == 0 or self.motors.is_stop:
            return None
        return self._last_frame_time + self.watchdog_s

    # --- input ----------------------------------------------------------------------

    def feed(self, data: bytes, t: float) -> list[ChipEvent]:
        """Bytes that arrived at time `t`: the body moves up to `t`, then the chip reads
        them. A `t` earlier than `time` is taken as `time` (the clock never runs back)."""
        self.advance(t)
        events = self.chip.feed(data, self.time)
        for event in events:
            if isinstance(event, Frame):
                self._accept(event)
            else:
                self._discard(event)
        return events

    def flush(self, t: float) -> list[Garbage]:
        """End of input at `t`: an unfinished frame still buffered is discarded and logged."""
        self.advance(t)
        events = self.chip.flush(self.time)
        for event in events:
            self._discard(event)
        return events

    def _accept(self, frame: Frame) -> None:
        self.motors = frame.code
        self.body.set_drives(frame.code)
        self._last_frame_time = frame.t
        self.frames.append((frame.t, frame.code))
        if self.log is not None:
            self.log.frame(t=frame.t - self.start_time, mono=frame.t, code=frame.code, state=self.state())

    def _discard(self, garbage: Garbage) -> None:
        log.debug("discarded %r at t=%.3f", garbage.data, garbage.t - self.start_time)
        if self.log is not None:
            self.log.malformed(t=garbage.t - self.start_time, mono=garbage.t, data=garbage.data)

    # --- time -----------------------------------------------------------------------

    def advance(self, t: float) -> None:
        """Simulate up to absolute time `t` (no-op if `t` is not later than `time`)."""
        while t > self.time:
            deadline = self.watchdog_deadline
            if deadline is not None and deadline <= t:
                self._simulate(deadline)
                self._trip_watchdog()
            else:
                self._simulate(t)

    def _trip_watchdog(self) -> None:
        log.warning(
            "watchdog: no frame for %.3f s, stopping motors (last code %s) at t=%.3f",
            self.watchdog_s,
            self.motors,
            self.time - self.start_time,
        )
        self.watchdog_trips.append(self.time)
        self.motors = STOP
        self.body.set_drives(STOP)

    def _simulate(self, t: float) -> None:
        start = self.time
        span = t - start
        if span <= 0:
            self.time = max(self.time, t)
            return
        dt = self.dt
        steps = math.floor(span / dt + 1e-9)
        step = self.body.step
        trail_due = self._next_sample
        for i in range(1, steps + 1):
            step(dt)
            if start + i * dt >= trail_due - 1e-9:
                self.time = start + i * dt
                self._sample()
                trail_due = self._next_sample
        rest = span - steps * dt
        if rest > 1e-12:
            step(rest)
        self.time = t
        if t >= self._next_sample - 1e-9:
            self._sample()

    def _sample(self) -> None:
        b = self.body
        self.trajectory.append((self.time - self.start_time, b.x_m, b.y_m, b.heading_deg))
        # A fixed grid from the start, so samples do not drift by a step each time.
        while self._next_sample <= self.time + 1e-9:
            self._next_sample += self._trail_every

    # --- output ---------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """The robot at the current sim time, JSON-able."""
        state: dict[str, Any] = {"t": self.time - self.start_time}
        state.update(self.body.state())
        state["motors"] = self.motors.as_dict()
        return state
