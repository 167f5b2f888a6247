"""How much faster than real time the emulator runs headless (target >= 50x).

Plays a dance-like code stream for N simulated seconds: the open motion, a 2 s drive
(into a free box of the robot's size in the box configuration), then the
library's dance (spin track + nod track merged into one code stream, with keepalives
every 0.5 s as the scheduler sends them), over and over. Reports simulated seconds per
wall second for a few configurations, from one run each.

    /work/venv/bin/python benchmarks/emulator_speed.py [--seconds 60] [--render dance.png]
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from babi.protocol import MotorCode  # noqa: E402
from firmware_emulator.emulator import Emulator  # noqa: E402

OPEN = [
    ("00002+", 300),
    ("00000+", 1000),
    ("00002+", 300),
    ("00000+", 1000),
    ("00002+", 300),
    ("00000+", 1000),
    ("00010+", 1000),
    ("00000+", 300),
    ("01100+", 2000),
    ("00000+", 300),
]
"""Open, then drive 0.4 m towards the face (into the box, when there is one)."""


def dance_codes() -> list[tuple[str, int]]:
    """The library's dance, tracks merged on a 50 ms grid into (code, hold ms) steps."""
    library = tomllib.loads((ROOT / "babi/motions/library.toml").read_text())
    tracks = [t for t in library["motions"]["dance"]["tracks"] if "steps" in t]
    timelines: list[list[tuple[int, int, dict[str, str]]]] = []
    for track in tracks:
        start, timeline = 0, []
        for step in track["steps"]:
            drives = {k: v for k, v in step.items() if k not in ("ms", "code")}
            timeline.append((start, start + step["ms"], drives))
            start += step["ms"]
        timelines.append(timeline)
    end = max(tl[-1][1] for tl in timelines)
    steps: list[tuple[str, int]] = []
    for t in range(0, end, 50):
        drives: dict[str, str] = {}
        for timeline in timelines:
            for a, b, d in timeline:
                if a <= t < b:
                    drives.update(d)
        code = str(MotorCode.from_drives(drives))
        if steps and steps[-1][0] == code:
            steps[-1] = (code, steps[-1][1] + 50)
        else:
            steps.append((code, 50))
    return steps


def stream(seconds: float) -> list[tuple[float, bytes]]:
    """(time, bytes) to feed, with keepalives every 0.5 s during long holds."""
    out: list[tuple[float, bytes]] = []
    t = 0.0
    plan = OPEN + dance_codes() * 1000
    for code, ms in plan:
        hold = ms / 1000.0
        k = 0.0
        while k < hold - 1e-9:
            out.append((t + k, code.encode()))
            k += 0.5
        t += hold
        if t >= seconds:
            break
    return [(tt, data) for tt, data in out if tt < seconds]


def run(
    label: str, seconds: float, feed: list[tuple[float, bytes]], *, step_hz: float, box: bool, garbage: bool
) -> tuple[float, Emulator]:
    emu = Emulator(step_hz=step_hz)
    if box:
        emu.body.add_box(x_m=0.25, y_m=0.0)
    started = time.perf_counter()
    with tqdm(total=round(seconds), desc=label, unit="sim s", leave=False, file=sys.stderr) as bar:
        shown = 0
        for t, data in feed:
            emu.feed(data, t)
            if garbage:
                emu.feed(b"x7+", t)
            if int(t) > shown:
                bar.update(int(t) - shown)
                shown = int(t)
        emu.advance(seconds)
        bar.update(round(seconds) - shown)
    wall = time.perf_counter() - started
    return wall, emu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per configuration")
    parser.add_argument("--render", type=Path, help="also draw the 500 Hz run's trajectory (.png/.svg)")
    args = parser.parse_args()

    feed = stream(args.seconds)
    codes = {data for _, data in feed}
    print(f"stream: {len(feed)} frames over {args.seconds:.0f} simulated s, {len(codes)} distinct codes")
    configs = [
        ("500 Hz", 500.0, False, False),
        ("500 Hz + box", 500.0, True, False),
        ("500 Hz + garbage", 500.0, False, True),
        ("1000 Hz", 1000.0, False, False),
    ]
    print(f"{'configuration':<20} {'wall s':>8} {'sim s / wall s':>15} {'steps/s':>10}  final pose")
    first: Emulator | None = None
    for label, hz, box, garbage in configs:
        wall, emu = run(label, args.seconds, feed, step_hz=hz, box=box, garbage=garbage)
        first = first or emu
        s = emu.state()
        print(
            f"{label:<20} {wall:8.3f} {args.seconds / wall:14.0f}x {args.seconds * hz / wall:10.0f}  "
            f"x={s['x_m']:+.3f} y={s['y_m']:+.3f} yaw={s['yaw_deg']:+.0f} deg, "
            f"{emu.frame_count} frames, {emu.malformed_count} discarded, {len(emu.watchdog_trips)} watchdog"
        )
    target = 50.0
    wall, _ = run("check", args.seconds, feed, step_hz=500.0, box=False, garbage=False)
    factor = args.seconds / wall
    print(
        f"default config again: {factor:.0f}x real time (target >= {target:.0f}x): {'OK' if factor >= target else 'BELOW TARGET'}"
    )
    if args.render is not None and first is not None:
        from firmware_emulator.render import render

        print(f"rendered {render(first, args.render)}")
    return 0 if factor >= target else 1


if __name__ == "__main__":
    sys.exit(main())
