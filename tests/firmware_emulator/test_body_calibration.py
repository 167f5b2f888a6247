"""The thesis figures (6.1) from the thesis motions (Figs. 35-39), in virtual time."""

from __future__ import annotations

import math

import pytest

from firmware_emulator.emulator import Emulator

OPEN = [
    ("00002+", 300),
    ("00000+", 1000),
    ("00002+", 300),
    ("00000+", 1000),
    ("00002+", 300),
    ("00000+", 1000),
    ("00010+", 1000),
    ("00000+", 0),
]
CLOSE = [("00020+", 1000), ("00001+", 900), ("00000+", 0)]
COME_ON = [("01000+", 900), ("00100+", 900), ("00000+", 0)]


def play(emu: Emulator, steps: list[tuple[str, int]], t: float = 0.0) -> float:
    """Send each code at its computed time; returns the time after the last hold."""
    for code, ms in steps:
        emu.feed(code.encode(), t)
        t += ms / 1000.0
    emu.advance(t)
    return t


def hold(emu: Emulator, code: str, start: float, seconds: float, keepalive_s: float = 0.5) -> float:
    """Hold a code for `seconds`, re-sending it like the scheduler's keepalive does."""
    t = start
    while t < start + seconds - 1e-9:
        emu.feed(code.encode(), t)
        t = min(t + keepalive_s, start + seconds)
    emu.advance(start + seconds)
    return start + seconds


@pytest.mark.parametrize("code, sign", [("01100+", 1.0), ("02200+", -1.0)])
def test_both_wheels_give_a_steady_0_2_m_per_s(code: str, sign: float) -> None:
    emu = Emulator()
    hold(emu, code, 0.0, 1.0)
    x1 = emu.state()["x_m"]
    hold(emu, code, 1.0, 4.0)
    state = emu.state()
    speed = (state["x_m"] - x1) / 4.0
    assert speed == pytest.approx(sign * 0.2, rel=0.05)
    assert abs(state["y_m"]) < 0.001 and abs(state["heading_deg"]) < 0.5
    assert state["speed_mps"] == pytest.approx(sign * 0.2, rel=0.05)


def test_wheels_reach_speed_quickly_and_stop_quickly() -> None:
    emu = Emulator()
    emu.feed(b"01100+", 0.0)
    emu.advance(0.1)
    assert emu.state()["speed_mps"] == pytest.approx(0.2, rel=0.05)
    emu.feed(b"00000+", 1.0)
    x_stop = emu.state()["x_m"]
    emu.advance(1.2)
    assert emu.state()["speed_mps"] == pytest.approx(0.0, abs=1e-6)
    assert emu.state()["x_m"] - x_stop < 0.01


def test_open_is_upright_at_2_9_s_and_fully_open_at_the_end() -> None:
    emu = Emulator()
    assert emu.state()["height_mm"] == pytest.approx(36.0)
    assert emu.state()["form"] == "closed"
    emu.feed(b"00002+", 0.0)
    emu.advance(0.3)
    assert emu.state()["upper_joint_deg"] == pytest.approx(30.0, abs=0.01)
    play(emu, OPEN[1:4], 0.3)  # up to the start of the third pulse at 2.6 s
    emu.feed(b"00002+", 2.6)
    emu.advance(2.8)
    assert emu.state()["upper_joint_deg"] < 85.0
    emu.advance(2.9)
    assert emu.state()["upper_joint_deg"] == pytest.approx(90.0, abs=0.01)
    emu.feed(b"00000+", 2.9)
    emu.advance(3.9)
    assert emu.state()["upper_joint_deg"] == pytest.approx(90.0, abs=0.01)
    play(emu, OPEN[6:], 3.9)
    state = emu.state()
    assert state["height_mm"] == pytest.approx(170.0, abs=3.0)
    assert state["form"] == "open"
    assert math.hypot(state["x_m"], state["y_m"]) < 1e-6


def test_open_all_at_once_matches_the_thesis_figures() -> None:
    emu = Emulator()
    end = play(emu, OPEN)
    assert end == pytest.approx(4.9)
    assert emu.state()["height_mm"] == pytest.approx(170.0, abs=3.0)
    assert emu.state()["lower_joint_deg"] == pytest.approx(30.0, abs=0.01)
    assert emu.frame_count == len(OPEN) and emu.malformed_count == 0


def test_close_returns_it_to_the_closed_box() -> None:
    emu = Emulator()
    t = play(emu, OPEN)
    play(emu, CLOSE, t + 1.0)
    state = emu.state()
    assert state["height_mm"] == pytest.approx(36.0, abs=3.0)
    assert state["form"] == "closed"
    assert state["upper_joint_deg"] == pytest.approx(0.0, abs=0.01)
    assert state["lower_joint_deg"] == pytest.approx(0.0, abs=0.01)


def test_joints_stop_at_their_end_stops() -> None:
    emu = Emulator(watchdog_s=0)
    emu.feed(b"20002+", 0.0)
    emu.advance(3.0)
    assert emu.state()["upper_joint_deg"] == 90.0
    assert emu.state()["camera_lift"] == 1.0
    emu.feed(b"10001+", 3.0)
    emu.advance(6.0)
    assert emu.state()["upper_joint_deg"] == 0.0
    assert emu.state()["camera_lift"] == 0.0


def test_rotation_spins_in_place() -> None:
    emu = Emulator(watchdog_s=0)
    emu.feed(b"01200+", 0.0)
    emu.advance(1.0)  # past the grip-limited spin-up (about 0.14 s)
    yaw_1s = emu.state()["yaw_deg"]
    emu.advance(2.0)
    rate = abs(emu.state()["yaw_deg"] - yaw_1s) / 1.0
    emu.feed(b"00000+", 2.0)
    emu.advance(2.5)
    state = emu.state()
    assert abs(state["yaw_deg"]) > 360.0
    # Kinematics: the wheels roll 0.2 m/s in opposite directions on a 70 mm track.
    expected_rate = math.degrees(2 * 0.2 / emu.body.params.track_mm * 1000.0)
    assert rate == pytest.approx(expected_rate, rel=0.02)
    assert math.hypot(state["x_m"], state["y_m"]) < 0.01


def test_come_on_steps_towards_the_face_one_wheel_at_a_time() -> None:
    emu = Emulator()
    emu.feed(b"01000+", 0.0)
    right_wheel_before = emu.body.wheel_points_m()[1]
    emu.advance(0.9)
    right_wheel_after = emu.body.wheel_points_m()[1]
    assert math.dist(right_wheel_before, right_wheel_after) < 0.005  # pivots on the held wheel
    assert abs(emu.state()["heading_deg"]) > 45.0
    end = play(emu, COME_ON[1:], 0.9)
    emu.advance(end + 0.5)  # let the last slip settle
    state = emu.state()
    assert math.hypot(state["x_m"], state["y_m"]) > 0.05
    assert state["x_m"] > 0.01  # a net step along the face direction it started with
    assert abs(state["heading_deg"]) < 15.0  # the second pivot undoes most of the first's turn


def push_robot_and_box(mass_kg: float) -> tuple[Emulator, float]:
    emu = Emulator()
    params = emu.body.params
    front = (params.length_mm / 2 - params.axle_offset_mm) / 1000.0
    start_x = front + params.length_mm / 2000.0 + 0.02
    emu.body.add_box(x_m=start_x, y_m=0.0, mass_kg=mass_kg)
    hold(emu, "01100+", 0.0, 3.0)
    return emu, start_x


def test_it_pushes_a_box_of_its_own_size_and_weight() -> None:
    emu, start_x = push_robot_and_box(0.2)
    box = emu.state()["boxes"][0]
    assert box["x_m"] - start_x > 0.4  # 3 s at 0.2 m/s, minus the 2 cm gap
    assert abs(box["y_m"]) < 0.01
    assert emu.state()["x_m"] > 0.4


def test_a_box_ten_times_heavier_does_not_move() -> None:
    emu, start_x = push_robot_and_box(2.0)
    box = emu.state()["boxes"][0]
    assert box["x_m"] - start_x < 0.005
    assert emu.state()["x_m"] < 0.03  # stalled against it, wheels slipping
