"""The reliability suite's figures, in one run: what the daemon survives and how it ends.

Every part runs the real thing as a user or an attacker would meet it - `babi run` as its
own process, the body on the emulator's pty, chat servers on 127.0.0.1, clients on the
Unix socket - and every loop is bounded in count and time:

1. fuzz: random and mutated request lines over the control socket; each must get exactly
   one answer, the daemon must not die, its memory must not grow
2. configs: every broken config of tests/support/broken_configs.py given to `babi run`:
   refused in one line naming file, line and key, and never started
3. signals: each terminating signal mid-dance; the last code the chip got, the exit code,
   the socket (SIGKILL as the contrast: only the chip's watchdog stops the body)
4. kill -9 during case-base writes: torn files, acknowledged cases lost, temp files left
   after the next open
5. soak: `say` at a steady rate for a long while; RSS per request (linear fit after warm-up)
6. chat faults: a chat server that refuses, hangs, is slow, answers 500, garbage, 200 MB,
   a trickle or JSON nested 20,000 deep; time to the fallback answer against the deadline

    python benchmarks/reliability.py [--quick] [--soak-s 600] [--rate 2] [--png FILE] [--json FILE]

--quick is a smoke run (tests/test_reliability_benchmark.py): fewer of everything.
Timing figures taken while other work loads the machine are noisy.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.support.broken_configs import KEYED, WHOLE_FILE, write  # noqa: E402
from tests.support.faulty_chat import FaultyChatServer, refused_url  # noqa: E402

PYTHON = sys.executable
QUIET = '[speech]\nengine = "null"\nrealtime = false\n[audio]\nplayer = "null"\n[daemon]\nlog_level = "warning"\n'
TEXTS = ["open", "close", "turn around", "come on", "dance please", "stop", "tell me a joke", "what time is it",
         "are you happy", "what is the tallest mountain", "can I chat with you", "sing please"]  # fmt: skip


def progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS")


# --- a daemon and a body as their own processes ------------------------------------------


@dataclass
class Daemon:
    proc: subprocess.Popen[bytes]
    socket: Path
    log: Path

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


def start_daemon(work: Path, config: str, *args: str, wait_s: float = 60) -> Daemon:
    path = work / "config.toml"
    path.write_text(QUIET + config)
    sock = work / "babi.sock"
    log = work / "daemon.log"
    with log.open("w") as err:
        proc = subprocess.Popen(
            [PYTHON, "-m", "babi", "run", "--config", str(path), "--socket", str(sock), *args],
            stdout=subprocess.DEVNULL, stderr=err, cwd=REPO, env={**os.environ, "BABI_STATE_DIR": str(work / "state")},
        )  # fmt: skip
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"daemon exited {proc.returncode}: {log.read_text()[-2000:]}")
        if sock.exists():
            try:
                if request(sock, {"type": "status"}, timeout=5).get("ok"):
                    return Daemon(proc, sock, log)
            except OSError:
                pass
        time.sleep(0.05)
    proc.kill()
    raise RuntimeError("daemon did not start")


def request(sock: Path, payload: dict[str, Any], *, timeout: float = 30) -> dict[str, Any]:
    with socket.socket(socket.AF_UNIX) as s:
        s.settimeout(timeout)
        s.connect(str(sock))
        s.sendall(json.dumps(payload).encode() + b"\n")
        data = b""
        while not data.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    return json.loads(data)


@dataclass
class Body:
    proc: subprocess.Popen[str]
    pty: str
    log: Path

    def codes(self) -> list[str]:
        return [json.loads(line).get("code") for line in self.log.read_text().splitlines() if '"code"' in line]

    def stop(self) -> None:
        self.proc.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(10)


def start_body(work: Path) -> Body:
    log = work / "frames.jsonl"
    proc = subprocess.Popen(
        [PYTHON, "-m", "firmware_emulator", "--pty", "--log", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO,
    )  # fmt: skip
    assert proc.stdout is not None
    first = proc.stdout.readline().strip()
    if not first.startswith("pty: "):
        raise RuntimeError(f"emulator said {first!r}")
    return Body(proc, first.removeprefix("pty: "), log)


@contextlib.contextmanager
def workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="babi-rel-") as name:
        yield Path(name)


# --- 1. fuzzed socket messages -----------------------------------------------------------


def fuzz_lines(n: int, rng: random.Random) -> Iterator[bytes]:
    valid = [
        {"type": "say", "text": "open"}, {"type": "status"}, {"type": "stop"}, {"type": "motion", "name": "nod"},
        {"type": "listen", "path": "/etc/hostname"}, {"type": "say", "text": "tell me a joke", "source": "fuzz"},
    ]  # fmt: skip
    junk: list[Any] = [None, True, 0, -1, 1.5, "", "x" * 5000, [], {}, [1, 2], {"a": 1}, "\ud800", 10**25]
    for i in range(n):
        kind = i % 10
        if kind == 0:
            line = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 200)))
        elif kind == 1:
            base = dict(rng.choice(valid))
            base[rng.choice(["type", "text", "name", "path", "source", "realtime", "x"])] = rng.choice(junk)
            line = json.dumps(base).encode()
        elif kind == 2:
            depth = rng.choice([100, 999, 1000, 5000, 20000])
            line = b"[" * depth + b"]" * depth if rng.random() < 0.5 else b'{"a":' * depth + b"1" + b"}" * depth
        elif kind == 3:
            line = b'{"type": "say", "text": ' + b"9" * rng.choice([4300, 4301, 10000, 60000]) + b"}"
        elif kind == 4:
            line = rng.choice([b"", b" ", b"\t", b"\r", b"   \r"])
        elif kind == 5:
            line = b'{"type": "say", "text": "' + b"a" * rng.choice([100, 65000, 70000]) + b'"}'
        elif kind == 6:
            text = json.dumps(rng.choice(valid)).encode()
            cut = rng.randint(0, len(text))
            line = text[:cut] + bytes([rng.getrandbits(8)]) + text[cut + 1 :]
        elif kind == 7:
            line = rng.choice([b"NaN", b"Infinity", b'{"type": "say", "text": NaN}', b"1e999", b"null", b'"say"'])
        elif kind == 8:
            line = json.dumps(rng.choice(valid)).encode()
        else:
            line = "".join(chr(rng.randint(0, 0x2FFFF)) for _ in range(rng.randint(1, 50))).encode("utf-8", "replace")
        yield line.replace(b"\n", b" ")


def fuzz(n: int) -> dict[str, Any]:
    rng = random.Random(20261215)
    with workdir() as work:
        daemon = start_daemon(work, "")
        rss0 = rss_kb(daemon.proc.pid)
        sent = answered = missing = reconnects = 0
        conn: socket.socket | None = None
        buffer = b""
        try:
            for i, line in enumerate(fuzz_lines(n, rng)):
                if conn is None:
                    conn = socket.socket(socket.AF_UNIX)
                    conn.settimeout(10)
                    conn.connect(str(daemon.socket))
                    buffer = b""
                    reconnects += 1
                closed = False
                try:
                    conn.sendall(line + b"\n")
                except OSError:
                    closed = True  # the daemon closed on an over-long line; its answer may be in
                sent += 1
                try:
                    while b"\n" not in buffer:
                        chunk = conn.recv(65536)
                        if not chunk:
                            closed = True
                            break
                        buffer += chunk
                except (TimeoutError, OSError):
                    closed = True
                if b"\n" in buffer:
                    reply, buffer = buffer.split(b"\n", 1)
                    answered += isinstance(json.loads(reply), dict)
                else:
                    missing += 1
                if closed or len(line) > 64 * 1024:
                    conn.close()
                    conn = None
                if daemon.proc.poll() is not None:
                    break
                if (i + 1) % 1000 == 0:
                    progress(f"fuzz: {i + 1}/{n} sent, {answered} answered")
        finally:
            if conn is not None:
                conn.close()
        alive = daemon.proc.poll() is None
        rss1 = rss_kb(daemon.proc.pid) if alive else 0
        status_ok = alive and request(daemon.socket, {"type": "status"}).get("ok", False)
        daemon.stop()
        tracebacks = daemon.log.read_text().count("Traceback")
    return {
        "sent": sent, "answered": answered, "unanswered": missing, "crashes": 0 if alive else 1,
        "tracebacks": tracebacks, "rss_start_mb": rss0 / 1024, "rss_end_mb": rss1 / 1024,
        "serving_after": bool(status_ok), "connections": reconnects,
    }  # fmt: skip


# --- 2. broken configs -----------------------------------------------------------------------


def configs(limit: int | None) -> dict[str, Any]:
    keyed = KEYED if limit is None else KEYED[:limit]
    whole = WHOLE_FILE if limit is None else WHOLE_FILE[: max(1, limit // 4)]
    results = {"keyed": 0, "keyed_ok": 0, "whole": 0, "whole_ok": 0, "started": 0, "failures": []}
    with workdir() as work:
        cases: list[tuple[str, str | bytes, str | None]] = [*keyed, *[(n, d, None) for n, d in whole]]
        for number, (name, text, key) in enumerate(cases, 1):
            case_dir = work / f"case{number}"
            case_dir.mkdir()
            path = write(case_dir, name, text)
            sock = case_dir / "s.sock"
            try:
                out = subprocess.run(
                    [PYTHON, "-m", "babi", "run", "--config", str(path), "--socket", str(sock)],
                    capture_output=True, text=True, timeout=60, cwd=REPO, env={**os.environ, "BABI_STATE_DIR": str(case_dir)},
                )  # fmt: skip
                rc, err = out.returncode, out.stderr.strip()
            except subprocess.TimeoutExpired:
                rc, err = None, "still running after 60 s"
            started = rc is None or rc == 0 or " ready: " in err
            # The error is the last line, in one line; what the daemon logged at start before
            # it found the fault (plugins loading, at the config's log level) may come first.
            last = err.splitlines()[-1] if err else ""
            clean = last.startswith("babi: ") and "Traceback" not in err
            if key is not None:
                results["keyed"] += 1
                good = clean and re.match(rf"babi: {re.escape(str(path))}:\d+: {re.escape(key)}: ", last)
                results["keyed_ok"] += bool(good) and not started
            else:
                results["whole"] += 1
                good = clean and len(err.splitlines()) == 1 and last.startswith(f"babi: {path}")
                results["whole_ok"] += bool(good) and not started
            results["started"] += started
            if not good or started:
                results["failures"].append(f"{name}: {last[:300]}")
            if number % 10 == 0:
                progress(f"configs: {number}/{len(cases)}")
    return results


# --- 3. signals mid-dance --------------------------------------------------------------------


def signals(names: list[str]) -> list[dict[str, Any]]:
    rows = []
    for name in names:
        sig = getattr(signal, name)
        with workdir() as work:
            body = start_body(work)
            try:
                daemon = start_daemon(work, "", "--port", body.pty)
                request(daemon.socket, {"type": "say", "text": "dance please"})
                time.sleep(1.0)
                moving = body.codes()[-1]
                daemon.proc.send_signal(sig)
                try:
                    rc = daemon.proc.wait(20)
                except subprocess.TimeoutExpired:
                    daemon.proc.kill()
                    rc = daemon.proc.wait()
                time.sleep(0.3 if sig != signal.SIGKILL else 0.0)
                codes = body.codes()
                rows.append({
                    "signal": name, "moving_before": moving, "last_code": codes[-1], "exit": rc,
                    "socket_removed": not daemon.socket.exists(),
                })  # fmt: skip
            finally:
                body.stop()
        progress(f"signals: {name} -> last code {rows[-1]['last_code']}, exit {rows[-1]['exit']}")
    return rows


# --- 4. kill -9 during case-base writes ---------------------------------------------------------

WRITER = r"""
import sys
from babi.design.cases import CaseBase
path, start = sys.argv[1], int(sys.argv[2])
base = CaseBase.load(path, dimensions=10)
print("ready", flush=True)
i = start
while True:
    genes = [float((i // 11 ** k) % 11) for k in range(10)]
    base.add(genes, 5.0)  # score 5: the writer's; the 600 cases it started from have score 10
    print(f"ack {i}", flush=True)
    i += 1
"""


def case_id(genes: tuple[float, ...]) -> int:
    return int(sum(int(g) * 11**k for k, g in enumerate(genes)))


def kill9(runs: int) -> dict[str, Any]:
    from babi.design.cases import Case, CaseBase
    from babi.errors import DesignError

    rng = random.Random(9)
    torn = lost = orphans_left = orphans_made = 0
    acked: set[int] = set()
    with workdir() as work:
        path = work / "cases.json"
        CaseBase(10, [Case((float(k % 11),) * 10, 10.0) for k in range(600)]).save(path)
        next_id = 0
        for run in range(runs):
            proc = subprocess.Popen(
                [PYTHON, "-c", WRITER, str(path), str(next_id)], stdout=subprocess.PIPE, text=True, cwd=REPO
            )
            assert proc.stdout is not None
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(rng.uniform(0.0, 0.2))
            proc.kill()
            proc.wait()
            for line in proc.stdout.read().splitlines():
                if line.startswith("ack "):
                    acked.add(int(line.split()[1]))
            next_id = max([next_id, *acked]) + 1
            orphans_made += len(list(work.glob(".cases.json.*.tmp")))
            try:
                base = CaseBase.load(path, dimensions=10)
            except DesignError:
                torn += 1
                continue
            ids = {case_id(c.genes) for c in base if c.score == 5.0}
            lost = len(acked - ids)
            orphans_left += len(list(work.glob(".cases.json.*.tmp")))
            if (run + 1) % 20 == 0:
                progress(f"kill -9: {run + 1}/{runs}")
    return {"runs": runs, "torn": torn, "acknowledged": len(acked), "lost_acknowledged": lost,
            "temp_files_left_by_kills": orphans_made, "temp_files_after_next_open": orphans_left}  # fmt: skip


# --- 5. soak -------------------------------------------------------------------------------


def soak(seconds: float, rate: float, warmup_s: float) -> dict[str, Any]:
    with workdir() as work:
        daemon = start_daemon(work, "")
        pid = daemon.proc.pid
        samples: list[tuple[float, int, int]] = []  # (t, requests so far, RSS kB)
        start = time.monotonic()
        sent = errors = 0
        next_sample = start
        try:
            while (now := time.monotonic()) - start < seconds:
                reply = request(daemon.socket, {"type": "say", "text": TEXTS[sent % len(TEXTS)]})
                sent += 1
                errors += not reply.get("ok")
                if now >= next_sample:
                    samples.append((now - start, sent, rss_kb(pid)))
                    next_sample += 5.0
                    if len(samples) % 12 == 0:
                        progress(
                            f"soak: {now - start:.0f}/{seconds:.0f} s, {sent} requests, RSS {samples[-1][2] / 1024:.1f} MB"
                        )
                delay = start + sent / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            samples.append((time.monotonic() - start, sent, rss_kb(pid)))
        finally:
            alive = daemon.proc.poll() is None
            daemon.stop()
    fit = [(n, kb) for t, n, kb in samples if t >= warmup_s]
    slope = float(np.polyfit([n for n, _ in fit], [kb for _, kb in fit], 1)[0]) if len(fit) >= 3 else float("nan")
    return {
        "seconds": seconds, "rate": rate, "requests": sent, "errors": errors, "alive": alive,
        "rss_start_mb": samples[0][2] / 1024, "rss_end_mb": samples[-1][2] / 1024,
        "slope_kb_per_request": slope, "warmup_s": warmup_s, "samples": samples,
    }  # fmt: skip


# --- 6. chat faults -------------------------------------------------------------------------

MODES = ["ok", "refused", "hang", "slow", "http500", "garbage", "huge", "trickle", "deep"]


def chat_faults(per_mode: int, deadline_s: float) -> list[dict[str, Any]]:
    server = FaultyChatServer(slow_s=deadline_s * 2)
    rows = []
    try:
        with workdir() as work:
            refused = refused_url()
            for mode in MODES:
                server.mode = "ok" if mode == "refused" else mode
                url = refused if mode == "refused" else server.url
                config = (
                    f'[chat]\nbackend = "openai"\nbase_url = "{url}"\nmodel = "m"\n'
                    f"timeout_s = {deadline_s}\nretry_s = 0\n"
                )
                mode_dir = work / mode
                mode_dir.mkdir()
                daemon = start_daemon(mode_dir, config)
                try:
                    rss0 = rss_kb(daemon.proc.pid)
                    times, answers = [], []
                    for i in range(per_mode):
                        t0 = time.monotonic()
                        reply = request(daemon.socket, {"type": "say", "text": f"what is the tallest mountain {i}"})
                        times.append(time.monotonic() - t0)
                        answers.append(reply.get("reply", ""))
                    rss1 = rss_kb(daemon.proc.pid)
                finally:
                    daemon.stop()
                fallback = sum("LLM" not in a for a in answers)
                rows.append({
                    "mode": mode, "requests": per_mode, "fallback_answers": fallback,
                    "p50_s": float(np.median(times)), "max_s": float(max(times)), "deadline_s": deadline_s,
                    "rss_growth_mb": (rss1 - rss0) / 1024,
                })  # fmt: skip
                progress(f"chat: {mode}: max {max(times):.2f} s (deadline {deadline_s:g} s)")
    finally:
        server.close()
    return rows


# --- the report --------------------------------------------------------------------------


@dataclass
class Goals:
    failed: list[str] = field(default_factory=list)

    def check(self, ok: bool, what: str) -> str:
        if not ok:
            self.failed.append(what)
        return "yes" if ok else "**no**"


def report(results: dict[str, Any]) -> tuple[str, list[str]]:
    goals = Goals()
    f, c, k, s = results["fuzz"], results["configs"], results["kill9"], results["soak"]
    lines = ["| check | figure | goal | met |", "|---|---|---|---|"]
    lines.append(
        f"| fuzzed socket messages | {f['sent']} sent, {f['answered']} answered, {f['crashes']} crashes, "
        f"{f['tracebacks']} tracebacks; RSS {f['rss_start_mb']:.1f} -> {f['rss_end_mb']:.1f} MB | >= 10,000, all "
        f"answered, 0 crashes | {goals.check(f['answered'] == f['sent'] and not f['crashes'] and not f['tracebacks'] and f['serving_after'], 'fuzz')} |"
    )
    total = c["keyed"] + c["whole"]
    ok = c["keyed_ok"] + c["whole_ok"]
    lines.append(
        f"| broken configs | {ok}/{total} refused with a one-line error, no traceback ({c['keyed_ok']}/{c['keyed']} "
        f"with file, line and key; {c['whole_ok']}/{c['whole']} not configs at all, naming the file); "
        f"{c['started']} started | 100 %, "
        f"none starting | {goals.check(ok == total and not c['started'], 'configs')} |"
    )
    for row in results["signals"]:
        killed = row["signal"] == "SIGKILL"
        expected = -signal.SIGKILL if killed else 128 + getattr(signal, row["signal"])
        met = killed or (row["last_code"] == "00000+" and row["exit"] == expected and row["socket_removed"])
        lines.append(
            f"| {row['signal']} mid-dance (moving: {row['moving_before']}) | last code {row['last_code']}, exit "
            f"{row['exit']}, socket {'removed' if row['socket_removed'] else 'left'} | "
            f"{'(contrast: cannot be caught)' if killed else '00000+, exit 128+N, removed'} | "
            f"{'-' if killed else goals.check(met, row['signal'])} |"
        )
    lines.append(
        f"| kill -9 during case-base writes | {k['runs']} kills: {k['torn']} torn, {k['lost_acknowledged']} of "
        f"{k['acknowledged']} acknowledged lost, {k['temp_files_left_by_kills']} temp files left by kills, "
        f"{k['temp_files_after_next_open']} after the next open | 0 torn, 0 lost, 0 left | "
        f"{goals.check(not k['torn'] and not k['lost_acknowledged'] and not k['temp_files_after_next_open'], 'kill9')} |"
    )
    judged = s["seconds"] >= 300  # a smoke run's minute is all warm-up: only its errors count
    soak_met = s["alive"] and not s["errors"] and (not judged or s["slope_kb_per_request"] <= 0.5)
    lines.append(
        f"| soak: say at {s['rate']:g}/s for {s['seconds']:.0f} s | {s['requests']} requests, {s['errors']} errors; "
        f"RSS {s['rss_start_mb']:.1f} -> {s['rss_end_mb']:.1f} MB, slope {s['slope_kb_per_request']:.3f} KB/request "
        f"after {s['warmup_s']:.0f} s | <= 0.5 KB/request{'' if judged else ' (not judged under 300 s)'} | "
        f"{goals.check(soak_met, 'soak')} |"
    )
    for row in results["chat"]:
        late = row["max_s"] - row["deadline_s"]
        fallback_needed = row["mode"] != "ok"
        met = (
            (not fallback_needed or row["fallback_answers"] == row["requests"])
            and late <= 0.2
            and row["rss_growth_mb"] < 50
        )
        lines.append(
            f"| chat server: {row['mode']} | answered in p50 {row['p50_s']:.2f} s, max {row['max_s']:.2f} s "
            f"(deadline {row['deadline_s']:g} s); {row['fallback_answers']}/{row['requests']} by the fallback; RSS "
            f"{row['rss_growth_mb']:+.1f} MB | <= deadline + 0.2 s, RSS bounded | {goals.check(met, 'chat ' + row['mode'])} |"
        )
    return "\n".join(lines), goals.failed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a smoke run: fewer of everything")
    parser.add_argument("--fuzz", type=int, default=None, help="fuzzed messages (default 10,000; quick 600)")
    parser.add_argument("--soak-s", type=float, default=None, help="soak length (default 600 s; quick 20 s)")
    parser.add_argument("--rate", type=float, default=None, help="say requests per second in the soak (default 2)")
    parser.add_argument("--kills", type=int, default=None, help="kill -9 runs (default 100; quick 5)")
    parser.add_argument("--png", type=Path, help="draw the soak's RSS to this file")
    parser.add_argument("--json", type=Path, help="write every figure to this file")
    args = parser.parse_args()
    quick = args.quick
    fuzz_n = args.fuzz or (600 if quick else 10_000)
    soak_s = args.soak_s or (20.0 if quick else 600.0)
    rate = args.rate or (10.0 if quick else 2.0)
    kills = args.kills or (5 if quick else 100)
    started = time.monotonic()
    results: dict[str, Any] = {}
    progress(f"1/6 fuzz: {fuzz_n} messages")
    results["fuzz"] = fuzz(fuzz_n)
    progress("2/6 broken configs")
    results["configs"] = configs(8 if quick else None)
    progress("3/6 signals mid-dance")
    names = ["SIGHUP", "SIGTERM", "SIGKILL"] if quick else [
        "SIGTERM", "SIGINT", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2", "SIGXCPU", "SIGXFSZ", "SIGPWR", "SIGKILL",
    ]  # fmt: skip
    results["signals"] = signals(names)
    progress(f"4/6 kill -9 during writes x{kills}")
    results["kill9"] = kill9(kills)
    progress(f"5/6 soak: {soak_s:.0f} s at {rate:g} say/s")
    results["soak"] = soak(soak_s, rate, warmup_s=min(60.0, soak_s / 4))
    progress("6/6 chat faults")
    results["chat"] = chat_faults(1 if quick else 5, deadline_s=1.0 if quick else 2.0)
    table, failed = report(results)
    print(table)
    print(f"\n{len(failed)} goal(s) missed{': ' + ', '.join(failed) if failed else ''}; "
          f"took {time.monotonic() - started:.0f} s")  # fmt: skip
    for failure in results["configs"]["failures"]:
        print(f"config not refused as it should be: {failure}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=str))
    if args.png:
        draw(results["soak"], args.png)
    return 1 if failed else 0


def draw(soak_result: dict[str, Any], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = soak_result["samples"]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot([n for _, n, _ in samples], [kb / 1024 for _, _, kb in samples], marker=".", lw=1)
    ax.axvline(
        next((n for t, n, _ in samples if t >= soak_result["warmup_s"]), 0),
        color="grey",
        ls=":",
        label="end of warm-up",
    )
    ax.set_xlabel("say requests")
    ax.set_ylabel("daemon RSS (MB)")
    ax.set_title(
        f"soak: {soak_result['rate']:g} say/s for {soak_result['seconds']:.0f} s, "
        f"{soak_result['slope_kb_per_request']:.3f} KB/request"
    )
    ax.legend()
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
