"""Does a full agenda slow BaBi down? Intent + skill latency and start-up with 10,000 items.

The in-process daemon (null speech, the built-in emulator) with an agenda of N pending
items (reminders, timers, alarms and appointments spread over a year) answers a mix of
utterances: commands ("open" is matched and played), chat, and the secretary's own
requests (list, today's schedule, a new reminder: an INSERT that is on disk, fsync and
all, before the answer). Each figure is the daemon-side time from `submit` to the reply
(what `babi say --json` reports as ``timings_ms.reply``), as a distribution per kind.
Start-up is `Daemon.start()` with the empty and with the full agenda, best of 3.

Target (issue 14): intent + skill p99 <= 5 ms with 10,000 stored items; start-up not
slower with them.

    python benchmarks/secretary.py [--items 10000] [--rounds 200]
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import random
import statistics
import tempfile
import time
from pathlib import Path

from tqdm import tqdm

from babi.config import parse_config
from babi.daemon import Daemon
from babi.secretary.store import Agenda, agenda_path

CONFIG = '[speech]\nengine = "null"\nrealtime = false\n[audio]\nplayer = "null"\n[daemon]\nplugin_dirs = []\n'

UTTERANCES = {
    "command (open)": ["open"],
    "chat (built-in)": ["Can I chat with you?", "你高兴吗?"],
    "skill: list": ["what are my reminders", "我有哪些提醒"],
    "skill: schedule": ["what's on my schedule today", "明天有什么安排"],
    "skill: add (on disk)": ["remind me to water the plants in 2 hours", "提醒我两个小时后喝水"],
    "skill: cancel": ["cancel the reminder to nothing like this"],
}


def fill(path: Path, n: int, seed: int = 14) -> None:
    rng = random.Random(seed)
    kinds = ("reminder", "timer", "alarm", "event")
    now = time.time()
    with Agenda(path) as agenda:
        agenda.db.execute("BEGIN")
        for i in range(n):
            agenda.db.execute(
                "INSERT INTO items (kind, text, due, language, created) VALUES (?, ?, ?, ?, ?)",
                (
                    rng.choice(kinds),
                    f"task number {i}",
                    now + rng.uniform(3600, 365 * 86400),
                    rng.choice(("en", "zh")),
                    now,
                ),
            )
        agenda.db.execute("COMMIT")


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


async def start_time(state: Path, sock: Path) -> float:
    os.environ["BABI_STATE_DIR"] = str(state)
    best = float("inf")
    for _ in range(3):
        daemon = Daemon(parse_config(CONFIG), socket=sock)
        t0 = time.perf_counter()
        await daemon.start()
        best = min(best, time.perf_counter() - t0)
        await daemon.close()
    return best


async def latencies(state: Path, sock: Path, rounds: int) -> dict[str, list[float]]:
    os.environ["BABI_STATE_DIR"] = str(state)
    daemon = Daemon(parse_config(CONFIG), socket=sock)
    await daemon.start()
    out: dict[str, list[float]] = {k: [] for k in UTTERANCES}
    try:
        for texts in UTTERANCES.values():  # warm-up
            await daemon._on_say({"text": texts[0]})
        for r in tqdm(range(rounds), desc="rounds", unit="round"):
            for kind, texts in UTTERANCES.items():
                reply = await daemon._on_say({"text": texts[r % len(texts)]})
                out[kind].append(reply["timings_ms"]["reply"])
                if kind == "command (open)":
                    await daemon.intents.stop()  # type: ignore[union-attr]
    finally:
        await daemon.close()
    return out


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--items", type=int, default=10000)
    parser.add_argument("--rounds", type=int, default=200)
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        empty, full = Path(tmp) / "empty", Path(tmp) / "full"
        empty.mkdir()
        fill(agenda_path(full), args.items)
        t_empty = await start_time(empty, Path(tmp) / "a.sock")
        t_full = await start_time(full, Path(tmp) / "b.sock")
        print(f"start-up (best of 3): empty agenda {t_empty * 1000:.1f} ms, {args.items} items {t_full * 1000:.1f} ms")
        for label, state in (("empty agenda", empty), (f"{args.items} items", full)):
            results = await latencies(state, Path(tmp) / "c.sock", args.rounds)
            print(f"\n{label}: daemon-side submit -> reply, ms ({args.rounds} each)")
            print(f"{'utterance':<22} {'p50':>8} {'p90':>8} {'p99':>8} {'max':>8}")
            for kind, values in results.items():
                print(
                    f"{kind:<22} {statistics.median(values):8.3f} {pct(values, 0.9):8.3f} "
                    f"{pct(values, 0.99):8.3f} {max(values):8.3f}"
                )


if __name__ == "__main__":
    asyncio.run(main())
