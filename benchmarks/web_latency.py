"""Event -> visible change in the browser: how long after the daemon publishes an event the
face page and the control page show it.

Runs the emulator on a pty and `babi run` as their own processes, opens the face page
(phone size) and the control page (desktop size) in headless Chromium (Debian's, through
Playwright), then says things to BaBi over the control socket. Each page marks every
message that changes it (window.babi.marks: the event's `wall` time from the daemon, the
time the DOM was changed, and the time of the next animation frame, when it is painted).
Both clocks are this host's Unix time; the script checks how far apart they are.

    python benchmarks/web_latency.py [--events 100] [--json] [--png FILE]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from playwright.sync_api import Page, sync_playwright

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.support.browser import CHROMIUM, CHROMIUM_ARGS

SAYINGS = ["Are you happy?", "What is the capital of Atlantis?", "Can I chat with you?", "Tell me a joke"]
"""Answers with pleasure, sadness, pleasure and none: the face changes with most of them."""


def start(tmp: Path) -> tuple[subprocess.Popen, subprocess.Popen, Path, str]:
    emulator = subprocess.Popen(
        [sys.executable, "-m", "firmware_emulator", "--pty", "--log", str(tmp / "frames.jsonl")],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert emulator.stdout is not None
    pty = emulator.stdout.readline().strip().removeprefix("pty: ")
    config = tmp / "config.toml"
    config.write_text(
        '[speech]\nengine = "null"\nrate_wpm = 400\n[audio]\nplayer = "null"\n[daemon]\nlog_level = "warning"\n'
        '[web]\nport = 0\n[face]\nneutral = "surprise"\n'
    )
    sock = tmp / "babi.sock"
    daemon = subprocess.Popen(
        [sys.executable, "-m", "babi", "run", "--config", str(config), "--socket", str(sock), "--port", pty],
        stderr=subprocess.DEVNULL,
        env={**os.environ, "BABI_STATE_DIR": str(tmp / "state")},
    )
    deadline = time.monotonic() + 30
    url = None
    while time.monotonic() < deadline and url is None:
        time.sleep(0.1)
        if sock.exists():
            status = call(sock, {"type": "status"})
            if status.get("ok") and status["body"]["link"]["state"] == "connected":
                url = status["web"]["url"]
    if url is None:
        raise SystemExit("the daemon did not start")
    return emulator, daemon, sock, url


def call(sock: Path, payload: dict) -> dict:
    """One control-socket request, in a thread: sync Playwright keeps a loop running in this one."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, request(sock, payload)).result()


async def request(sock: Path, payload: dict) -> dict:
    reader, writer = await asyncio.open_unix_connection(str(sock))
    try:
        writer.write(json.dumps(payload).encode() + b"\n")
        await writer.drain()
        return json.loads(await reader.readline())
    finally:
        writer.close()


def clock_offset(page: Page) -> tuple[float, float]:
    """(page clock - host clock, uncertainty), in ms, from the tightest of 20 readings."""
    best = None
    for _ in range(20):
        before = time.time()
        page_now = page.evaluate("(performance.timeOrigin + performance.now()) / 1000")
        after = time.time()
        reading = ((page_now - (before + after) / 2) * 1000, (after - before) * 500)
        if best is None or reading[1] < best[1]:
            best = reading
    assert best is not None
    return best


def stats(values: list[float]) -> dict[str, float]:
    a = np.array(values)
    return {
        "n": int(a.size),
        "p50_ms": round(float(np.percentile(a, 50)), 2),
        "p95_ms": round(float(np.percentile(a, 95)), 2),
        "max_ms": round(float(a.max()), 2),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--events", type=int, default=100, help="events measured per page (default 100)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--png", type=Path)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        emulator, daemon, sock, url = start(Path(tmp))
        try:
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                face = browser.new_page(viewport={"width": 360, "height": 740})
                face.goto(url + "face")
                face.wait_for_function("() => document.getElementById('face').dataset.emotion === 'surprise'")
                control = browser.new_page(viewport={"width": 1280, "height": 900})
                control.goto(url)
                control.wait_for_function("() => document.querySelectorAll('#commands button').length > 0")
                offset = clock_offset(face)

                def face_marks() -> list[dict]:
                    return [m for m in face.evaluate("window.babi.marks") if m["what"] in ("mouth", "emotion")]

                said = 0
                while len(face_marks()) < args.events and said < 10 * args.events:
                    call(sock, {"type": "say", "text": SAYINGS[said % len(SAYINGS)]})
                    said += 1
                    time.sleep(0.35)
                    if said % 10 == 0:
                        print(f"said {said}, face changes {len(face_marks())}", file=sys.stderr, flush=True)
                time.sleep(1.0)
                moving_from = time.time()
                call(sock, {"type": "say", "text": "dance"})  # body frames while it moves
                deadline = time.monotonic() + 20
                while time.monotonic() < deadline:
                    moving = [m for m in control.evaluate("window.babi.marks") if m["what"] == "body"]
                    if len([m for m in moving if m["wall"] >= moving_from]) > args.events:
                        break
                    time.sleep(0.2)
                call(sock, {"type": "stop"})
                face_all = face_marks()[: args.events]
                control_all = control.evaluate("window.babi.marks")
                rows = [m for m in control_all if m["what"] == "utterance"][: args.events]
                body = [m for m in control_all if m["what"] == "body" and m["wall"] >= moving_from][: args.events]
                body_rate = 0.0
                if len(body) > 1:
                    body_rate = (len(body) - 1) / (body[-1]["applied"] - body[0]["applied"])
                browser.close()
        finally:
            daemon.terminate()
            daemon.wait(15)
            emulator.terminate()
            emulator.wait(10)

    def series(marks: list[dict], key: str) -> list[float]:
        return [(m[key] - m["wall"]) * 1000 - offset[0] for m in marks if m.get(key) is not None]

    result = {
        "clock_offset_ms": round(offset[0], 3),
        "clock_uncertainty_ms": round(offset[1], 3),
        "said": said,
        "face_page": {"dom": stats(series(face_all, "applied")), "painted": stats(series(face_all, "painted"))},
        "control_page_utterances": {"dom": stats(series(rows, "applied")), "painted": stats(series(rows, "painted"))},
        "control_page_body": {
            "dom": stats(series(body, "applied")),
            "painted": stats(series(body, "painted")),
            "frames_per_s": round(body_rate, 1),
        },
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(
            f"{said} say requests; clock check: page - host = {offset[0]:+.3f} ms (+- {offset[1]:.3f} ms), subtracted below"
        )
        print(f"{'':28} {'':8} {'n':>4} {'p50':>9} {'p95':>9} {'max':>9}")
        for name, key in (
            ("face page (mouth, emotion)", "face_page"),
            ("control page (utterances)", "control_page_utterances"),
            ("control page (body frames)", "control_page_body"),
        ):
            for stage in ("dom", "painted"):
                s = result[key][stage]
                print(
                    f"{name:28} {stage:8} {s['n']:>4} {s['p50_ms']:>7.2f}ms {s['p95_ms']:>7.2f}ms {s['max_ms']:>7.2f}ms"
                )
        print(f"body frames on the control page while it moves: {body_rate:.1f} per second")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        data = [
            series(face_all, "applied"),
            series(face_all, "painted"),
            series(rows, "applied"),
            series(rows, "painted"),
            series(body, "applied"),
            series(body, "painted"),
        ]
        labels = ["face\nDOM", "face\npainted", "utterance\nDOM", "utterance\npainted", "body\nDOM", "body\npainted"]
        ax.boxplot(data, whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.axhline(100, color="#c00000", ls="--", lw=1, label="goal: 100 ms")
        ax.set_ylabel("event -> page [ms]")
        ax.set_title(f"babi web pages: event to visible change ({args.events} events each; whiskers p5-p95)")
        ax.legend(loc="upper right")
        ax.set_yscale("log")
        args.png.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.png, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
