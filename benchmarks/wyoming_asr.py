"""End of speech -> first motor code: babi's local recognizer against a Wyoming one.

Two daemons run side by side, each driving its own emulator on a pty, with the same
config except ``[voice.asr] backend``: "vosk" (in-process), and "wyoming" against
`babi serve asr` on loopback (a third process). The same paced WAV of spoken commands
(espeak-ng, 3 voices, clean and white noise at 20 dB) is sent to each as a
``babi listen`` request, alternating A, B, A, B, ... so that whatever else loads the
machine loads both alike; each record carries the daemon's own "end of speech -> first
code" (loop time of the last speech frame -> the code handed to the transport).

Nothing here is tuned: both paths use the defaults, so there is no tuning split to keep
apart; the target is the issue's (Wyoming p50 and p95 within +30 ms of local), judged on
the clips both paths heard as commands in the same round, so that both figures are over
the same utterances.

    python benchmarks/wyoming_asr.py                # 2 rounds per path, ~6 min, table + PNG
    python benchmarks/wyoming_asr.py --rounds 1 --quick --json
"""

from __future__ import annotations

import argparse
import asyncio
import bisect
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import wave
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from babi.client import request  # noqa: E402
from babi.voice.capture.source import SAMPLE_RATE  # noqa: E402
from tests.mqtt.broker import free_port  # noqa: E402
from tests.support.clips import make_clip, silence  # noqa: E402

COMMANDS = ["open", "close", "come on", "dance", "sing", "turn around"]
VOICES = [("en-us", 160), ("en-gb", 170), ("en+f3", 140)]
TARGET_MS = 30.0


def corpus(quick: bool) -> tuple[bytes, list[str], list[float]]:
    """The WAV's audio, each clip's text, and where each clip starts (seconds)."""
    snrs = [None] if quick else [None, 20.0]
    pcm, texts, starts = [], [], []
    at = 0.0
    for snr in snrs:
        for voice, rate in VOICES:
            for i, text in enumerate(COMMANDS):
                clip = make_clip(text, voice=voice, rate=rate, snr_db=snr, seed=i).pcm
                starts.append(at)
                pcm += [clip, silence(0.4)]
                at += (len(clip) + len(pcm[-1])) / (2 * SAMPLE_RATE)
                texts.append(text)
    return b"".join(pcm), texts, starts


def by_clip(records: list[dict[str, Any]], starts: list[float]) -> dict[int, float]:
    """Clip index -> end of speech -> first code, for the clips a pass heard as a command
    (the first such utterance of each clip)."""
    firsts: dict[int, float] = {}
    for r in records:
        first = r["extra"].get("timings_ms", {}).get("first_code")
        if first is None:
            continue
        # By where the speech ended: in noise the VAD opens the utterance in the previous clip's tail.
        clip = bisect.bisect_right(starts, r["speech_end_s"]) - 1
        firsts.setdefault(clip, first)
    return firsts


def write_wav(path: Path, pcm: bytes) -> None:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(SAMPLE_RATE)
        w.writeframes(pcm)


class Process:
    def __init__(self, args: list[str], log: Path, *, ready: str | None = None) -> None:
        self.log = log
        self.proc = subprocess.Popen(
            args, stdout=subprocess.PIPE if ready else subprocess.DEVNULL, stderr=log.open("w"), text=True, cwd=REPO
        )
        self.first = ""
        if ready:
            assert self.proc.stdout is not None
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                line = self.proc.stdout.readline()
                if not line and self.proc.poll() is not None:
                    raise SystemExit(f"{args[:4]} exited: {log.read_text()}")
                if ready in line:
                    self.first = line.strip()
                    return
            raise SystemExit(f"{args[:4]} not ready: {log.read_text()}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


async def wait_ready(sock: Path, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if sock.exists():
            try:
                status = await request(sock, {"type": "status"}, timeout=5)
                if status.get("ok") and status["body"]["link"]["state"] == "connected":
                    return
            except Exception:
                pass
        await asyncio.sleep(0.2)
    raise SystemExit(f"daemon on {sock} not ready")


def start_daemon(tmp: Path, name: str, pty: str, asr: str) -> tuple[Process, Path]:
    config = tmp / f"{name}.toml"
    config.write_text(
        '[speech]\nengine = "null"\nrealtime = false\n[audio]\nplayer = "null"\n[daemon]\nlog_level = "warning"\n'
        "[voice]\nhalf_duplex = false\n" + asr
    )
    sock = tmp / f"{name}.sock"
    args = [sys.executable, "-m", "babi", "run", "--config", str(config), "--socket", str(sock), "--port", pty]
    return Process(args, tmp / f"{name}.log"), sock


def stats(values: list[float]) -> dict[str, float | int | None]:
    if not values:
        return {"n": 0, "p50": None, "p95": None, "mean": None}
    a = np.asarray(values)
    return {
        "n": len(values),
        "p50": round(float(np.percentile(a, 50)), 1),
        "p95": round(float(np.percentile(a, 95)), 1),
        "mean": round(float(a.mean()), 1),
        "min": round(float(a.min()), 1),
        "max": round(float(a.max()), 1),
    }


async def run(args: argparse.Namespace) -> dict[str, Any]:
    pcm, texts, starts = corpus(args.quick)
    results: dict[str, list[dict[str, Any]]] = {"local": [], "wyoming": []}
    passes: dict[str, list[list[dict[str, Any]]]] = {"local": [], "wyoming": []}
    with tempfile.TemporaryDirectory(prefix="babi-bench-wyoming-") as d:
        tmp = Path(d)
        wav = tmp / "commands.wav"
        write_wav(wav, pcm)
        port = free_port()
        server = Process(
            [sys.executable, "-m", "babi", "serve", "asr", "--uri", f"tcp://127.0.0.1:{port}"],
            tmp / "serve.log",
            ready="listening on",
        )
        parts: list[Process] = [server]
        try:
            emulators = []
            for name in ("local", "wyoming"):
                emu = Process(
                    [sys.executable, "-m", "firmware_emulator", "--pty"], tmp / f"emu-{name}.log", ready="pty: "
                )
                parts.append(emu)
                emulators.append(emu.first.removeprefix("pty: "))
            asr = "[voice.asr]\n" + args.asr
            local, sock_local = start_daemon(tmp, "local", emulators[0], asr)
            remote, sock_remote = start_daemon(
                tmp, "wyoming", emulators[1], f'{asr}\nbackend = "wyoming"\nuri = "tcp://127.0.0.1:{port}"\n'
            )
            parts += [local, remote]
            await wait_ready(sock_local)
            await wait_ready(sock_remote)
            socks = {"local": sock_local, "wyoming": sock_remote}
            for rnd in range(args.rounds):
                for name in ("local", "wyoming") if rnd % 2 == 0 else ("wyoming", "local"):
                    t0 = time.monotonic()
                    reply = await request(
                        socks[name], {"type": "listen", "path": str(wav), "realtime": True}, timeout=900
                    )
                    if not reply.get("ok"):
                        raise SystemExit(f"{name}: {reply}")
                    results[name] += reply["utterances"]
                    passes[name].append(reply["utterances"])
                    print(
                        f"round {rnd + 1}/{args.rounds} {name}: {len(reply['utterances'])} utterances "
                        f"in {time.monotonic() - t0:.0f} s",
                        file=sys.stderr,
                        flush=True,
                    )
            fallbacks = (await request(sock_remote, {"type": "status"}))["voice"]["asr"]
        finally:
            for part in reversed(parts):
                part.stop()
    summary: dict[str, Any] = {"clips_per_pass": len(texts), "rounds": args.rounds, "cpus": os.cpu_count()}
    for name, records in results.items():
        first = [
            r["extra"]["timings_ms"]["first_code"]
            for r in records
            if r["extra"].get("timings_ms", {}).get("first_code") is not None
        ]
        final = [r["extra"]["timings_ms"]["final_text"] for r in records if r["extra"].get("timings_ms")]
        correct = sum(r["extra"]["command"] is not None for r in records)
        summary[name] = {
            "first_code_ms": stats(first),
            "final_text_ms": stats(final),
            "commands_heard": correct,
            "early_commits": sum(bool(r["early_commit"]) for r in records),
            "utterances": len(records),
        }
        summary[name]["_first"] = first
    summary["wyoming_service"] = fallbacks
    # The same clip in the same round on both paths, where both heard it as a command.
    deltas, local_paired, remote_paired = [], [], []
    for mine, theirs in zip(passes["local"], passes["wyoming"], strict=True):
        a, b = by_clip(mine, starts), by_clip(theirs, starts)
        for clip in sorted(a.keys() & b.keys()):
            local_paired.append(a[clip])
            remote_paired.append(b[clip])
            deltas.append(b[clip] - a[clip])
    summary["paired"] = {"local": stats(local_paired), "wyoming": stats(remote_paired), "delta": stats(deltas)}
    if args.records:
        args.records.write_text(json.dumps({"starts": starts, "texts": texts, "passes": passes}))
    summary["same_texts_on_both_paths"] = all(
        [r["text"] for r in x] == [r["text"] for r in y]
        for x, y in zip(passes["local"], passes["wyoming"], strict=True)
    )
    lp, wp = summary["local"]["first_code_ms"], summary["wyoming"]["first_code_ms"]
    if lp["p50"] is not None and wp["p50"] is not None:
        summary["delta_ms"] = {
            "p50": round(wp["p50"] - lp["p50"], 1),
            "p95": round(wp["p95"] - lp["p95"], 1),
            "mean": round(wp["mean"] - lp["mean"], 1),
        }
    pl, pw = summary["paired"]["local"], summary["paired"]["wyoming"]
    if pl["p50"] is not None and pw["p50"] is not None:
        summary["paired_delta_ms"] = {"p50": round(pw["p50"] - pl["p50"], 1), "p95": round(pw["p95"] - pl["p95"], 1)}
        summary["target_delta_ms"] = TARGET_MS
        summary["within_target"] = (
            summary["paired_delta_ms"]["p50"] <= TARGET_MS and summary["paired_delta_ms"]["p95"] <= TARGET_MS
        )
    return summary


def plot(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name, label in (("local", "local vosk (in-process)"), ("wyoming", "Wyoming: babi serve asr on loopback")):
        values = np.sort(np.asarray(summary[name]["_first"]))
        if len(values):
            ax.step(values, np.arange(1, len(values) + 1) / len(values), where="post", label=label)
    ax.set_xlabel("end of speech -> first motor code (ms)")
    ax.set_ylabel("share of commands")
    ax.set_title("Spoken commands through the daemon to the emulator on a pty")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=2, help="passes over the corpus per path (alternating)")
    parser.add_argument("--quick", action="store_true", help="clean speech only (18 commands a pass)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--records", type=Path, help="write every pass's records here (JSON)")
    parser.add_argument(
        "--asr", default="", help='more [voice.asr] settings for both daemons, e.g. "continued_end_silence_ms = 150"'
    )
    parser.add_argument("--png", type=Path, default=REPO / "docs" / "img" / "wyoming_asr_latency.png")
    args = parser.parse_args()
    summary = asyncio.run(run(args))
    if args.png:
        plot(summary, args.png)
    for name in ("local", "wyoming"):
        summary[name].pop("_first")
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{summary['clips_per_pass']} spoken commands x {summary['rounds']} rounds per path, {summary['cpus']} CPUs")
    print(
        f"{'path':10} {'n':>4} {'p50':>7} {'p95':>7} {'mean':>7} {'heard':>6} {'early':>6}   (end of speech -> first code, ms)"
    )
    for name in ("local", "wyoming"):
        s = summary[name]
        f = s["first_code_ms"]
        print(
            f"{name:10} {f['n']:>4} {f['p50']:>7} {f['p95']:>7} {f['mean']:>7} {s['commands_heard']:>6} {s['early_commits']:>6}"
        )
    if "delta_ms" in summary:
        d = summary["delta_ms"]
        print(f"all commands heard, wyoming - local: p50 {d['p50']:+} ms, p95 {d['p95']:+} ms, mean {d['mean']:+} ms")
    paired = summary["paired"]
    if paired["delta"]["n"]:
        pl, pw, pd = paired["local"], paired["wyoming"], paired["delta"]
        print(f"the same clips, heard as commands on both paths in the same round (n={pd['n']}):")
        print(f"  local   p50 {pl['p50']} ms, p95 {pl['p95']} ms;  wyoming p50 {pw['p50']} ms, p95 {pw['p95']} ms")
        verdict = "within" if summary["within_target"] else "NOT within"
        d = summary["paired_delta_ms"]
        print(
            f"  wyoming - local: p50 {d['p50']:+} ms, p95 {d['p95']:+} ms ({verdict} +{TARGET_MS:g} ms); "
            f"per clip median {pd['p50']:+} ms, p95 {pd['p95']:+} ms"
        )
    print(f"both paths heard the same texts in every round: {summary['same_texts_on_both_paths']}")
    print(f"Wyoming service: {summary['wyoming_service']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
