"""The study's JSON carries, per arm and per user model, seconds, actions, quality and censoring."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_the_study_json_has_the_figures_a_script_checks() -> None:
    result = subprocess.run(
        [
            sys.executable,
            "benchmarks/iec_study.py",
            "--users",
            "2",
            "--models",
            "precise,inconsistent",
            "--json",
            "--no-png",
            "--set",
            "CAP_S=200",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    out = json.loads(result.stdout)
    arms = ("selecting_all", "fusion")
    for block in (out, *out["models"]):
        for key in (
            "selecting_all_seconds",
            "fusion_seconds",
            "ratio_seconds",
            "selecting_all_actions",
            "fusion_actions",
            "ratio_actions",
            "p_value",
        ):
            assert isinstance(block[key], float), key
        assert block["ratio_seconds"] == block["selecting_all_seconds"] / block["fusion_seconds"]
        assert set(block["quality"]) == set(arms) and all(v >= 0 for v in block["quality"].values())
        assert set(block["censored"]) == set(arms)
        assert all(isinstance(v, int) and 0 <= v <= 6 for v in block["censored"].values())
    assert [m["model"] for m in out["models"]] == ["precise", "inconsistent"]
    inconsistent = out["models"][1]["parameters"]
    assert inconsistent["lapse"] > 0 and inconsistent["drift_sd"] > 0  # the model's parameters are in it
    assert out["seed"] == 2021 and out["tuning_seed"] != out["seed"]
    assert out["constants"]["CAP_S"] == 200.0 and out["klm_seconds"]["M"] == 1.35
    # a cap of 200 s of user time: every run either stopped satisfied or is counted as censored
    assert all(m["censored"]["fusion"] + m["censored"]["selecting_all"] <= 12 for m in out["models"])
