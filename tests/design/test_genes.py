from __future__ import annotations

import itertools

import pytest

from babi.design.genes import (
    LOWER_SWING,
    PULSE_PERIOD_MS,
    UPPER_SWING,
    Genes,
    duty_cycle,
    homing_on_ms,
    motion_from_genes,
)
from babi.errors import DesignError
from babi.protocol import Drive, Motor


def on_time(motion, motor: Motor, drive: Drive) -> int:  # type: ignore[no-untyped-def]
    timeline = motion.timeline()
    total = 0
    for (t, code), (t_next, _) in itertools.pairwise(timeline):
        if code[motor] is drive:
            total += t_next - t
    return total


def genes(lower_speed: int, lower_angle: int, upper_speed: int, upper_angle: int) -> Genes:
    return Genes((5, 5, 5, 5, 5, 5, lower_speed, lower_angle, upper_speed, upper_angle))


def test_genes_are_ten_whole_numbers_0_to_10() -> None:
    assert Genes.parse("1, 2 3,4,5,6,7,8,9,10").values == tuple(range(1, 11))
    assert Genes.of([1.0] * 10).values == (1,) * 10
    assert genes(1, 2, 3, 4)["upper_angle"] == 4
    for bad, match in (([1] * 9, "10 genes"), ([1] * 9 + [11], "p10"), ([1.5] + [1] * 9, "p1 must be a whole number")):
        with pytest.raises(DesignError, match=match):
            Genes.of(bad)
    with pytest.raises(DesignError, match="no gene named"):
        genes(1, 2, 3, 4)["nose"]


def test_angle_gene_sets_the_on_time_and_the_joint_comes_back() -> None:
    for angle in range(11):
        m = motion_from_genes(genes(4, angle, 7, angle))
        lower_out = on_time(m, Motor.LOWER_JOINT, LOWER_SWING.out)
        upper_out = on_time(m, Motor.UPPER_JOINT, UPPER_SWING.out)
        assert lower_out == round(LOWER_SWING.full_swing_on_ms * angle / 10)
        assert upper_out == round(UPPER_SWING.full_swing_on_ms * angle / 10)
        # back to rest: more drive the other way than out, so it ends against the stop
        assert on_time(m, Motor.LOWER_JOINT, LOWER_SWING.back) == homing_on_ms(lower_out)
        assert on_time(m, Motor.UPPER_JOINT, UPPER_SWING.back) == homing_on_ms(upper_out)
        if angle:
            assert homing_on_ms(upper_out) >= round(1.25 * upper_out) + 100


def test_speed_gene_is_the_duty_cycle_so_a_faster_motion_is_shorter() -> None:
    durations = [motion_from_genes(genes(s, 10, s, 10)).duration_ms for s in range(11)]
    assert durations == sorted(durations, reverse=True)
    assert durations[0] > 2.5 * durations[10]
    assert duty_cycle(0) == pytest.approx(0.2) and duty_cycle(10) == 1.0
    # at speed 10 the drive is continuous: one out hold, one back hold per joint
    m = motion_from_genes(genes(10, 10, 10, 10))
    lower_codes = [code[Motor.LOWER_JOINT] for _, code in m.timeline()]
    runs = [d for i, d in enumerate(lower_codes) if i == 0 or d is not lower_codes[i - 1]]
    assert runs == [Drive.FORWARD, Drive.STOP, Drive.REVERSE, Drive.STOP]


def test_slow_speed_pulses_within_the_period() -> None:
    m = motion_from_genes(genes(0, 10, 0, 0))
    track = m.motor_tracks[0]
    pulses = [s.ms for s in track.steps if s.code[Motor.LOWER_JOINT] is LOWER_SWING.out]
    assert all(p <= round(PULSE_PERIOD_MS * duty_cycle(0)) for p in pulses)
    assert len(pulses) == 13  # 500 ms of on-time in 40 ms pulses


def test_motion_uses_only_the_joints_and_ends_stopped() -> None:
    m = motion_from_genes(genes(3, 6, 8, 9), "anger")
    assert m.name == "anger"
    timeline = m.timeline()
    assert timeline[-1][1].is_stop and timeline[-1][0] == m.duration_ms
    for _, code in timeline:
        for motor in (Motor.CAMERA_LIFT, Motor.LEFT_WHEEL, Motor.RIGHT_WHEEL):
            assert code[motor] is Drive.STOP
        assert str(code).endswith("+") and len(bytes(code)) == 6


def test_no_swing_is_a_still_motion() -> None:
    m = motion_from_genes(genes(5, 0, 5, 0))
    assert all(code.is_stop for _, code in m.timeline())
    assert m.duration_ms > 0
