"""Designed motions played on the emulator (virtual time): the genes do what they say."""

from __future__ import annotations

import pytest

from babi.design.genes import Genes, motion_from_genes
from babi.motions import Motion, MotionLibrary

emulator = pytest.importorskip("firmware_emulator.emulator")


def play(emu, motion: Motion, start: float, *, sample_s: float = 0.01) -> list[dict]:  # type: ignore[no-untyped-def]
    """Feed the motion's code changes at their times; return states sampled along the way."""
    samples = []
    timeline = motion.timeline()
    for (t_ms, code), nxt in zip(timeline, timeline[1:] + [None]):
        emu.feed(bytes(code), start + t_ms / 1000)
        if nxt is None:
            break
        t = start + t_ms / 1000
        end = start + nxt[0] / 1000
        while t < end:
            t = min(end, t + sample_s)
            emu.advance(t)
            samples.append({**emu.state(), "since_start": t - start})
    return samples


def opened() -> tuple[object, float]:
    emu = emulator.Emulator(watchdog_s=2.0)
    open_motion = MotionLibrary.builtin()["open"]
    play(emu, open_motion, 0.0)
    return emu, open_motion.duration_ms / 1000 + 0.5


def genes(speed: int, angle: int) -> Genes:
    return Genes((5, 5, 5, 5, 5, 5, speed, angle, speed, angle))


def excursion(samples: list[dict], rest: dict, key: str) -> float:
    return max(abs(s[key] - rest[key]) for s in samples)


def test_the_swing_grows_with_the_angle_gene() -> None:
    swings = []
    for angle in (2, 5, 8, 10):
        emu, t0 = opened()
        emu.advance(t0)
        rest = emu.state()
        samples = play(emu, motion_from_genes(genes(6, angle)), t0)
        swings.append((excursion(samples, rest, "lower_joint_deg"), excursion(samples, rest, "upper_joint_deg")))
        # and it comes back to the open stance
        end = emu.state()
        assert end["upper_joint_deg"] == pytest.approx(rest["upper_joint_deg"], abs=1.0)
        assert end["lower_joint_deg"] == pytest.approx(rest["lower_joint_deg"], abs=1.0)
        assert end["height_mm"] == pytest.approx(rest["height_mm"], abs=2.0)
    lower = [s[0] for s in swings]
    upper = [s[1] for s in swings]
    assert lower == sorted(lower) and lower[0] > 0 and lower[-1] > 2 * lower[0]
    assert upper == sorted(upper) and upper[0] > 0 and upper[-1] > 2 * upper[0]


def test_the_motion_is_faster_with_the_speed_gene() -> None:
    times_to_peak = []
    for speed in (0, 5, 10):
        emu, t0 = opened()
        emu.advance(t0)
        rest = emu.state()
        samples = play(emu, motion_from_genes(genes(speed, 8)), t0)
        peak = max(samples, key=lambda s: abs(s["upper_joint_deg"] - rest["upper_joint_deg"]))
        times_to_peak.append(peak["since_start"])
        # the same swing at any speed: speed is the duty cycle, angle the on-time
        assert abs(peak["upper_joint_deg"] - rest["upper_joint_deg"]) == pytest.approx(36.0, abs=2.0)
    assert times_to_peak[0] > times_to_peak[1] > times_to_peak[2]
    assert times_to_peak[0] > 2.5 * times_to_peak[2]
