"""`say` latency through the real daemon: request -> reply, and request -> first code on the wire.

Starts the emulator on a pty and `babi run --port PTY` as separate processes, sends N `say`
requests over the control socket (commands and chat, built-in chat), and reads the
emulator's frame log, whose receive times (`mono`) are on the same clock as ours. Then it
sends a burst of requests at once: each must be answered or refused as busy, and the
daemon's memory must not grow without bound.

    python benchmarks/say_latency.py [--requests 500] [--burst 200] [--png FILE] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COMMANDS = ["open", "dance please", "come on", "turn around", "close", "sing please"]
CHATS = [
    "Can I chat with you?",
    "Are you happy?",
    "Tell me a joke",
    "What time is it?",
    "What is Newton's first law?",
    "What is your name?",
]


async def say(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, text: str) -> tuple[dict, float, float]:
    t0 = time.monotonic()
    writer.write(json.dumps({"type": "say", "text": text}).encode() + b"\n")
    try:
        await writer.drain()
    except ConnectionError:
        pass  # a refused connection: the daemon's busy answer is already in the reader
    reply = json.loads(await reader.readline())
    return reply, t0, time.monotonic()


async def sequential(sock: Path, n: int) -> list[tuple[str, dict, float, float]]:
    reader, writer = await asyncio.open_unix_connection(str(sock))
    results = []
    try:
        for i in range(n):
            is_command = i % 2 == 0
            text = COMMANDS[(i // 2) % len(COMMANDS)] if is_command else CHATS[(i // 2) % len(CHATS)]
            reply, t0, t1 = await say(reader, writer, text)
            results.append(("command" if is_command else "chat", reply, t0, t1))
            await asyncio.sleep(0.02 if is_command else 0)
            if (i + 1) % 50 == 0:
                print(f"\rsequential: {i + 1}/{n}", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)
    finally:
        writer.close()
    return results


async def burst(sock: Path, n: int) -> dict[str, int]:
    async def one(i: int) -> str:
        try:
            reader, writer = await asyncio.open_unix_connection(str(sock))
        except OSError as exc:
            return f"connect failed: {exc}"
        try:
            reply, _, _ = await say(reader, writer, CHATS[i % len(CHATS)])
        except (OSError, ValueError) as exc:
            return f"connection failed: {exc}"
        finally:
            writer.close()
        if reply.get("ok"):
            return "answered"
        return "busy" if str(reply.get("error", "")).startswith("busy") else f"error: {reply.get('error')}"

    outcomes = await asyncio.gather(*(one(i) for i in range(n)))
    counts: dict[str, int] = {}
    for outcome in outcomes:
        counts[outcome] = counts.get(outcome, 0) + 1
    return counts


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def stats(values: list[float]) -> dict[str, float]:
    a = np.array(values)
    return {
        "n": int(a.size),
        "p50_ms": round(float(np.percentile(a, 50)), 3),
        "p99_ms": round(float(np.percentile(a, 99)), 3),
        "max_ms": round(float(a.max()), 3),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--requests", type=int, default=500)
    parser.add_argument("--burst", type=int, default=200)
    parser.add_argument("--png", type=Path)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        log = tmpdir / "frames.jsonl"
        emulator = subprocess.Popen(
            [sys.executable, "-m", "firmware_emulator", "--pty", "--log", str(log)], stdout=subprocess.PIPE, text=True
        )
        assert emulator.stdout is not None
        pty = emulator.stdout.readline().strip().removeprefix("pty: ")
        config = tmpdir / "config.toml"
        config.write_text('[speech]\nengine = "null"\n[audio]\nplayer = "null"\n[daemon]\nlog_level = "warning"\n')
        sock = tmpdir / "babi.sock"
        daemon = subprocess.Popen(
            [sys.executable, "-m", "babi", "run", "--config", str(config), "--socket", str(sock), "--port", pty],
            stderr=subprocess.DEVNULL,
            env=os.environ.copy(),
        )
        try:
            deadline = time.monotonic() + 30
            while not sock.exists() and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.5)
            rss_start = rss_kb(daemon.pid)
            results = asyncio.run(sequential(sock, args.requests))
            time.sleep(0.5)
            frames = [json.loads(line) for line in log.read_text().splitlines() if '"code"' in line]
            rss_mid = rss_kb(daemon.pid)
            burst_counts = asyncio.run(burst(sock, args.burst))
            rss_burst = rss_kb(daemon.pid)
            burst_again = asyncio.run(burst(sock, args.burst))
            rss_end = rss_kb(daemon.pid)
        finally:
            daemon.send_signal(signal.SIGTERM)
            daemon.wait(15)
            emulator.send_signal(signal.SIGTERM)
            emulator.wait(15)

    reply_ms = {"command": [], "chat": []}
    first_code_ms: list[float] = []
    failures = 0
    for kind, reply, t0, t1 in results:
        if not reply.get("ok"):
            failures += 1
            continue
        reply_ms[kind].append((t1 - t0) * 1000)
        if kind == "command":
            first = next((f for f in frames if f["mono"] >= t0 and f["code"] != "00000+"), None)
            if first is not None:
                first_code_ms.append((first["mono"] - t0) * 1000)
    result = {
        "requests": args.requests,
        "failed": failures,
        "reply_command": stats(reply_ms["command"]),
        "reply_chat": stats(reply_ms["chat"]),
        "first_code_command": stats(first_code_ms),
        "target_first_code_p99_ms": 20.0,
        "burst": burst_counts,
        "burst_again": burst_again,
        "rss_kb": {
            "start": rss_start,
            "after_sequential": rss_mid,
            "after_burst": rss_burst,
            "after_second_burst": rss_end,
        },
    }

    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.6))
        bins = np.linspace(0, max(max(first_code_ms), max(reply_ms["chat"])) * 1.05, 60)
        ax.hist(first_code_ms, bins=bins, alpha=0.6, label="command: request -> first code on the wire")
        ax.hist(reply_ms["chat"], bins=bins, alpha=0.6, label="chat (built-in): request -> reply")
        ax.axvline(20, color="red", linestyle="--", label="target p99 = 20 ms")
        ax.set_xlabel("ms")
        ax.set_ylabel("requests")
        ax.set_title(f"babi say latency, {args.requests} requests over the socket")
        ax.legend(fontsize=8)
        fig.tight_layout()
        args.png.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.png, dpi=110)

    if args.json:
        print(json.dumps(result))
    else:
        for key in ("reply_command", "reply_chat", "first_code_command"):
            r = result[key]
            print(
                f"{key:20} n={r['n']:4}  p50 {r['p50_ms']:7.3f} ms  p99 {r['p99_ms']:7.3f} ms  max {r['max_ms']:7.3f} ms"
            )
        print(f"burst of {args.burst}: {burst_counts}; again: {burst_again}")
        print(f"daemon RSS (kB): {result['rss_kb']}")
        print("target: p99 request -> first code <= 20 ms")
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
