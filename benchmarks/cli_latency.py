"""How long `babi say open` takes as a whole process, against a running daemon.

Starts `babi run` (built-in emulator, no speech) on a private socket, then runs the
installed `babi say open` (and `babi status`) N times each, one after the other, timing
each whole process from spawn to exit; `python -c pass` gives the interpreter's own start
on this machine as the floor. Prints min / median / p90 / max per command and the median's
ratio to the floor.

    python benchmarks/cli_latency.py [--runs 40] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(argv: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False)
    elapsed = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed: {done.stderr.decode()}")
    return elapsed


def summary(samples: list[float]) -> dict[str, float]:
    ms = sorted(s * 1000 for s in samples)
    return {
        "min_ms": round(ms[0], 1),
        "median_ms": round(statistics.median(ms), 1),
        "p90_ms": round(ms[int(0.9 * (len(ms) - 1))], 1),
        "max_ms": round(ms[-1], 1),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    babi = shutil.which("babi") or str(Path(sys.executable).with_name("babi"))
    with tempfile.TemporaryDirectory() as tmp:
        sock = Path(tmp) / "babi.sock"
        config = Path(tmp) / "babi.toml"
        config.write_text('[speech]\nengine = "null"\n[audio]\nplayer = "null"\n')
        env = dict(os.environ, BABI_SOCKET=str(sock))
        daemon = subprocess.Popen([babi, "run", "--config", str(config)], env=env, stderr=subprocess.PIPE)
        try:
            deadline = time.monotonic() + 30
            while not sock.exists():
                if daemon.poll() is not None or time.monotonic() > deadline:
                    raise SystemExit(
                        f"the daemon did not start: {daemon.stderr.read().decode() if daemon.stderr else ''}"
                    )
                time.sleep(0.05)
            commands = {
                "python -c pass": [sys.executable, "-c", "pass"],
                "babi say open": [babi, "say", "open"],
                "babi status": [babi, "status"],
            }
            samples: dict[str, list[float]] = {name: [] for name in commands}
            for i in range(args.runs):
                for name, argv in commands.items():
                    samples[name].append(timed(argv, env))
                print(f"\rrun {i + 1}/{args.runs}", end="", file=sys.stderr, flush=True)
            print(file=sys.stderr)
        finally:
            daemon.send_signal(signal.SIGTERM)
            daemon.wait(10)
    result = {name: summary(values) for name, values in samples.items()}
    floor = result["python -c pass"]["median_ms"]
    for name in commands:
        result[name]["median_over_python_start"] = round(result[name]["median_ms"] / floor, 2)
    result["runs"] = args.runs  # type: ignore[assignment]
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{'command':16} {'min':>7} {'median':>7} {'p90':>7} {'max':>7}   x python start   ({args.runs} runs)")
    for name in commands:
        r = result[name]
        print(
            f"{name:16} {r['min_ms']:7.1f} {r['median_ms']:7.1f} {r['p90_ms']:7.1f} {r['max_ms']:7.1f}"
            f"   {r['median_over_python_start']:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
