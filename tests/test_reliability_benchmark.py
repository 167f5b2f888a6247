"""benchmarks/reliability.py --quick: every section runs and meets its goal (a smoke run;
the figures in docs/reliability.md come from the full run)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.conftest import REPO


def test_the_reliability_benchmark_smoke_run(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "benchmarks/reliability.py", "--quick", "--fuzz", "300", "--json", str(tmp_path / "r.json")],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=900,
    )
    assert out.returncode == 0, out.stdout + out.stderr[-3000:]
    assert "0 goal(s) missed" in out.stdout
    for row in (
        "fuzzed socket messages",
        "broken configs",
        "SIGHUP mid-dance",
        "kill -9 during",
        "soak:",
        "chat server: huge",
    ):
        assert row in out.stdout, row
    figures = json.loads((tmp_path / "r.json").read_text())
    assert figures["fuzz"]["sent"] == figures["fuzz"]["answered"] == 300
    assert {row["signal"]: row["last_code"] for row in figures["signals"]}["SIGHUP"] == "00000+"
