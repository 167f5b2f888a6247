"""Emulator: watchdog, clock, frame bookkeeping, state."""

from __future__ import annotations

import json
import logging

import pytest

from babi.errors import ConfigError
from babi.protocol import STOP, MotorCode
from firmware_emulator.chip import Frame, Garbage
from firmware_emulator.emulator import Emulator


def test_watchdog_stops_a_running_motor_at_exactly_watchdog_s(caplog: pytest.LogCaptureFixture) -> None:
    emu = Emulator(watchdog_s=2.0)
    with caplog.at_level(logging.WARNING, logger="firmware_emulator.emulator"):
        emu.feed(b"01100+", 0.0)
        emu.advance(5.0)
    assert emu.watchdog_trips == [2.0]
    assert emu.motors == STOP
    # Moved for exactly 2 s at 0.2 m/s, then slid to a stop within the grip.
    assert emu.state()["x_m"] == pytest.approx(0.4, abs=0.01)
    assert emu.state()["speed_mps"] == 0.0
    assert any("watchdog" in r.getMessage() and "01100+" in r.getMessage() for r in caplog.records)


def test_a_keepalive_resets_the_watchdog() -> None:
    emu = Emulator(watchdog_s=2.0)
    for t in (0.0, 1.5, 3.0):
        emu.feed(b"00002+", t)
    emu.advance(4.9)
    assert emu.watchdog_trips == []
    assert emu.motors == MotorCode.parse("00002+")
    emu.advance(5.5)
    assert emu.watchdog_trips == [5.0]


def test_the_watchdog_trips_inside_a_long_advance_not_at_its_end() -> None:
    emu = Emulator(watchdog_s=0.5)
    emu.feed(b"00002+", 0.0)
    emu.advance(10.0)
    assert emu.watchdog_trips == [0.5]
    assert emu.state()["upper_joint_deg"] == pytest.approx(50.0, abs=0.01)  # 0.5 s at 100 deg/s


def test_watchdog_zero_disables_it_and_stop_never_trips() -> None:
    emu = Emulator(watchdog_s=0)
    emu.feed(b"01100+", 0.0)
    emu.advance(10.0)
    assert emu.watchdog_trips == [] and emu.motors == MotorCode.parse("01100+")
    stopped = Emulator(watchdog_s=1.0)
    stopped.feed(b"00000+", 0.0)
    stopped.advance(10.0)
    assert stopped.watchdog_trips == [] and stopped.watchdog_deadline is None


def test_a_frame_at_the_deadline_comes_after_the_trip_and_drives_again() -> None:
    emu = Emulator(watchdog_s=1.0)
    emu.feed(b"02000+", 0.0)
    emu.feed(b"02000+", 1.0)
    assert emu.watchdog_trips == [1.0]
    assert emu.motors == MotorCode.parse("02000+")


def test_feed_returns_events_and_keeps_absolute_times() -> None:
    emu = Emulator(start_time=100.0)
    events = emu.feed(b"00002+xx+", 100.25)
    assert events == [Frame(100.25, MotorCode.parse("00002+")), Garbage(100.25, b"xx+")]
    assert emu.time == 100.25
    assert emu.frames == [(100.25, MotorCode.parse("00002+"))]
    assert emu.frame_count == 1 and emu.malformed_count == 1
    assert emu.state()["t"] == pytest.approx(0.25)


def test_the_clock_never_runs_back() -> None:
    emu = Emulator()
    emu.advance(2.0)
    emu.advance(1.0)
    assert emu.time == 2.0
    emu.feed(b"00002+", 1.5)
    assert emu.frames == [(2.0, MotorCode.parse("00002+"))]


def test_state_is_json_and_has_the_documented_keys() -> None:
    emu = Emulator()
    emu.body.add_box(x_m=0.5, y_m=0.0)
    emu.feed(b"21000+", 0.0)
    emu.advance(0.3)
    state = json.loads(json.dumps(emu.state()))
    for key in (
        "t",
        "x_m",
        "y_m",
        "heading_deg",
        "lower_joint_deg",
        "upper_joint_deg",
        "camera_lift",
        "height_mm",
        "motors",
    ):
        assert key in state
    assert state["motors"] == MotorCode.parse("21000+").as_dict()
    assert state["camera_lift"] == pytest.approx(0.375)
    assert state["boxes"] == [{"x_m": 0.5, "y_m": 0.0, "heading_deg": 0.0}]


def test_the_motors_follow_the_last_valid_frame_only() -> None:
    emu = Emulator()
    emu.feed(b"00002+", 0.0)
    emu.feed(b"00003+", 0.1)
    assert emu.motors == MotorCode.parse("00002+")
    assert emu.state()["upper_joint_deg"] == pytest.approx(10.0)


def test_a_trajectory_is_sampled_in_sim_time() -> None:
    emu = Emulator(watchdog_s=0)
    emu.feed(b"01100+", 0.0)
    emu.advance(2.0)
    times = [sample[0] for sample in emu.trajectory]
    assert times[0] == 0.0 and times[-1] == pytest.approx(2.0)
    assert 95 <= len(times) <= 105  # 50 Hz
    assert emu.trajectory[-1][1] == pytest.approx(0.4, rel=0.05)


@pytest.mark.parametrize("kwargs", [{"watchdog_s": -1.0}, {"step_hz": 0.0}, {"watchdog_s": float("nan")}])
def test_bad_parameters_are_refused_by_name(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match=next(iter(kwargs))):
        Emulator(**kwargs)
