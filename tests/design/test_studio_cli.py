"""`babi design studio`: serves the studio on loopback until SIGINT; refuses other hosts."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_the_standalone_studio_serves_and_stops_on_sigint(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "babi",
            "design",
            "--store",
            str(tmp_path / "s"),
            "studio",
            "--port",
            "0",
            "--work-dir",
            str(tmp_path / "w"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("design studio: http://127.0.0.1:"), line + (proc.stderr.read() if proc.poll() else "")
        url = line.split()[2]
        with urllib.request.urlopen(url, timeout=10) as r:
            assert b"babi design studio" in r.read()
        with urllib.request.urlopen(url + "api/session/anger", timeout=10) as r:
            state = json.loads(r.read())
        assert state["ok"] and state["name"] == "anger" and state["body"]["available"]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert list((tmp_path / "w" / "sessions").glob("anger-*.jsonl"))


def test_other_hosts_are_refused_with_the_reason() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "babi", "design", "studio", "--host", "0.0.0.0"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert result.returncode == 1 and "loopback only" in result.stderr
