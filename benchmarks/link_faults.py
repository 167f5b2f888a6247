"""Link faults over a real serial line: pull the emulator's pty mid-motion, bring it back.

Each cycle plays a motion through `SerialTransport` (the path is the emulator's stable
`--link` symlink), kills the emulator process mid-motion, starts a new one on the same link
path, and measures the time from the new emulator being up to its first received frame
(which must be `00000+`), how many codes the host tried to send while the link was down
(must be 0), and that the next motion plays. Backoff is babi's default (config
transport.link).

    python benchmarks/link_faults.py [--cycles 20] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from babi.body import Body
from babi.events import EventBus, LinkStateChanged
from babi.link import Backoff
from babi.motions import MotionLibrary
from babi.scheduler import Outcome
from babi.transport.serial import SerialTransport


class CountingSerial(SerialTransport):
    attempts_while_down = 0

    async def send(self, code):  # type: ignore[no-untyped-def]
        if not self.is_connected:
            CountingSerial.attempts_while_down += 1
        await super().send(code)


def start_emulator(log: Path, link: Path) -> tuple[subprocess.Popen[str], float]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "firmware_emulator", "--pty", "--log", str(log), "--link", str(link)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    proc.stdout.readline()
    return proc, time.monotonic()


def stop(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)


async def run(cycles: int, tmp: Path) -> dict:
    link = tmp / "babi-tty"
    library = MotionLibrary.builtin()
    rng = random.Random(1)
    emulator, _ = start_emulator(tmp / "log-0.jsonl", link)
    transport = CountingSerial(str(link))
    bus = EventBus()
    body = Body(transport, library, bus, backoff=Backoff())
    lost = asyncio.Event()
    bus.add_listener(lambda e: lost.set() if e.state == "lost" else None, LinkStateChanged)
    await body.start()
    reconnect_s: list[float] = []
    first_codes: list[str] = []
    survived = 0
    try:
        assert await body.link.wait_connected(10)
        for cycle in range(1, cycles + 1):
            run_ = await body.play_motion(rng.choice(["dance", "open", "rotation"]))
            await asyncio.sleep(rng.uniform(0.3, 1.5))
            lost.clear()
            stop(emulator)
            await asyncio.wait_for(lost.wait(), 5)
            aborted = (await asyncio.wait_for(run_.wait(), 5)).outcome is Outcome.ABORTED
            await asyncio.sleep(rng.uniform(0.0, 0.5))  # the cable stays out a while
            log = tmp / f"log-{cycle}.jsonl"
            emulator, t_back = start_emulator(log, link)
            if not await body.link.wait_connected(60):
                break
            await asyncio.sleep(0.05)
            frames = [json.loads(line) for line in log.read_text().splitlines() if '"code"' in line]
            first_codes.append(frames[0]["code"])
            reconnect_s.append(frames[0]["mono"] - t_back)
            after = await body.play_motion("come_on")
            finished = (await after.wait()).outcome is Outcome.FINISHED
            if aborted and finished and frames[0]["code"] == "00000+":
                survived += 1
            print(
                f"\rcycle {cycle}/{cycles}: reconnect {reconnect_s[-1] * 1000:.0f} ms",
                end="",
                file=sys.stderr,
                flush=True,
            )
        print(file=sys.stderr)
    finally:
        await body.close()
        stop(emulator)
    r = np.array(reconnect_s) * 1000
    return {
        "cycles": cycles,
        "survived": survived,
        "first_code_after_reconnect_always_stop": all(c == "00000+" for c in first_codes),
        "codes_sent_while_down": CountingSerial.attempts_while_down,
        "reconnect_ms": {
            "p50": round(float(np.percentile(r, 50)), 1),
            "p95": round(float(np.percentile(r, 95)), 1),
            "max": round(float(r.max()), 1),
        },
        "backoff": {"initial_s": Backoff().initial_s, "max_s": Backoff().max_s, "jitter": Backoff().jitter},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cycles", type=int, default=20)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        result = asyncio.run(run(args.cycles, Path(tmp)))
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"survived {result['survived']}/{result['cycles']}; first code after every reconnect 00000+: "
            f"{result['first_code_after_reconnect_always_stop']}; codes sent while down: {result['codes_sent_while_down']}"
        )
        r = result["reconnect_ms"]
        print(
            f"reconnect after the link returns: p50 {r['p50']} ms, p95 {r['p95']} ms, max {r['max']} ms "
            f"(backoff {result['backoff']})"
        )
    return 0 if result["survived"] == result["cycles"] else 1


if __name__ == "__main__":
    sys.exit(main())
