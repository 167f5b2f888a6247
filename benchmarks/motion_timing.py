"""Motion timing over a real pseudo-terminal: scheduled step boundary -> emulator receive time.

Runs the emulator as its own process (`python -m firmware_emulator --pty`), plays each motion
N times through the real serial transport, and compares every step's deadline (the
scheduler's loop clock, CLOCK_MONOTONIC) with the time the emulator's read returned the frame
(its `mono` field, the same clock). Prints p50 / p99 / max per motion and draws the
distribution.

    python benchmarks/motion_timing.py [--runs 20] [--png docs/img/motion_timing.png] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from babi.events import CodeSent
from babi.motions import MotionLibrary
from babi.scheduler import MotionScheduler
from babi.transport.serial import SerialTransport


async def play_runs(pty: str, names: list[str], runs: int) -> list[tuple[str, CodeSent]]:
    library = MotionLibrary.builtin()
    transport = SerialTransport(pty)
    await transport.open()
    scheduler = MotionScheduler(transport)
    sent: list[tuple[str, CodeSent]] = []
    current = {"name": ""}
    scheduler.bus.add_listener(lambda e: sent.append((current["name"], e)), CodeSent)
    async with scheduler:
        for name in names:
            for i in range(runs):
                current["name"] = name
                run = await scheduler.play(library[name])
                await run.wait()
                await asyncio.sleep(0.05)
                print(f"\r{name}: run {i + 1}/{runs}", end="", file=sys.stderr, flush=True)
            print(file=sys.stderr)
    await transport.close()
    return sent


def percentiles(values_ms: np.ndarray) -> dict[str, float]:
    return {
        "n": int(values_ms.size),
        "p50_ms": round(float(np.percentile(values_ms, 50)), 3),
        "p99_ms": round(float(np.percentile(values_ms, 99)), 3),
        "max_ms": round(float(values_ms.max()), 3),
        "mean_ms": round(float(values_ms.mean()), 3),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--motions", nargs="+", default=["open", "dance"])
    parser.add_argument("--png", type=Path, help="draw the error distribution here")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "frames.jsonl"
        emulator = subprocess.Popen(
            [sys.executable, "-m", "firmware_emulator", "--pty", "--log", str(log)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert emulator.stdout is not None
        pty = emulator.stdout.readline().strip().removeprefix("pty: ")
        try:
            sent = asyncio.run(play_runs(pty, args.motions, args.runs))
        finally:
            emulator.send_signal(signal.SIGTERM)
            emulator.wait(10)
        frames = [json.loads(line) for line in log.read_text().splitlines() if '"code"' in line]

    if len(frames) != len(sent):
        print(f"emulator received {len(frames)} frames but {len(sent)} were sent", file=sys.stderr)
        return 1
    errors: dict[str, list[float]] = {name: [] for name in args.motions}
    for (name, event), frame in zip(sent, frames):
        if frame["code"] != str(event.code):
            print(f"order mismatch: sent {event.code}, received {frame['code']}", file=sys.stderr)
            return 1
        if event.scheduled is not None:
            errors[name].append((frame["mono"] - event.scheduled) * 1000)
    result = {name: percentiles(np.array(values)) for name, values in errors.items()}
    result["all"] = percentiles(np.array([v for values in errors.values() for v in values]))
    result["target_p99_ms"] = 3.0
    result["runs"] = args.runs

    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.6))
        for name, values in errors.items():
            ax.hist(values, bins=60, alpha=0.6, label=f"{name} (n={len(values)})")
        ax.axvline(3.0, color="red", linestyle="--", label="target p99 = 3 ms")
        ax.set_xlabel("receive time - scheduled step boundary [ms]")
        ax.set_ylabel("steps")
        ax.set_title(f"Motion timing over a pty, {args.runs} runs each (p99 {result['all']['p99_ms']} ms)")
        ax.legend()
        fig.tight_layout()
        args.png.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.png, dpi=110)

    if args.json:
        print(json.dumps(result))
    else:
        for name in [*args.motions, "all"]:
            r = result[name]
            print(
                f"{name:6} n={r['n']:4}  p50 {r['p50_ms']:.3f} ms  p99 {r['p99_ms']:.3f} ms  max {r['max_ms']:.3f} ms"
            )
        print("target: p99 <= 3 ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
