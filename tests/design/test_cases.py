from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from babi.design.cases import SCHEMA, Case, CaseBase, estimate_score, max_distance
from babi.errors import DesignError


def test_estimate_is_thesis_equation_1() -> None:
    cases = [Case((0.0, 0.0), 8.0), Case((10.0, 0.0), 4.0)]
    dmax = 20.0
    # nearest is the first case, d = 5: (20 - 5) / 20 * 8
    assert estimate_score((3.0, 4.0), cases, dmax) == pytest.approx(6.0)
    # nearest is the second case, d = 1: (20 - 1) / 20 * 4
    assert estimate_score((10.0, 1.0), cases, dmax) == pytest.approx(3.8)
    # on a case: its score
    assert estimate_score((10.0, 0.0), cases, dmax) == pytest.approx(4.0)


def test_estimate_edge_cases() -> None:
    assert estimate_score((1.0, 2.0), [], 5.0) is None
    assert estimate_score((1.0, 1.0), [Case((1.0, 1.0), 7.0)], 0.0) == 7.0
    # farther than dmax (outside the set dmax was taken over): clipped to 0, never negative
    assert estimate_score((100.0, 0.0), [Case((0.0, 0.0), 7.0)], 10.0) == 0.0


def test_max_distance_is_the_largest_pairwise_distance() -> None:
    assert max_distance([(0, 0), (3, 4), (1, 1)]) == pytest.approx(5.0)
    assert max_distance([(2, 2)]) == 0.0
    assert max_distance([]) == 0.0


def test_case_base_persists_and_reloads(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "cases.json"
    base = CaseBase.load(path, dimensions=3)
    assert len(base) == 0 and not path.exists()
    base.add([1, 2, 3], 7)
    base.add([4, 5, 6], 2.5)
    base.rescore(1, 9)
    again = CaseBase.load(path, dimensions=3)
    assert [(c.genes, c.score) for c in again] == [((1.0, 2.0, 3.0), 7.0), ((4.0, 5.0, 6.0), 9.0)]
    again.remove(0)
    assert [c.genes for c in CaseBase.load(path, dimensions=3)] == [(4.0, 5.0, 6.0)]
    assert json.loads(path.read_text())["version"] == 1
    assert not list(path.parent.glob(".*.tmp"))


def test_bad_scores_and_genes_are_refused(tmp_path: Path) -> None:
    base = CaseBase(3, path=tmp_path / "c.json")
    for bad in (-1, 11, float("nan"), "x"):
        with pytest.raises(DesignError, match="score"):
            base.add([1, 2, 3], bad)  # type: ignore[arg-type]
    with pytest.raises(DesignError, match="3 finite genes"):
        base.add([1, 2], 5)
    with pytest.raises(DesignError, match="no case 4"):
        base.rescore(4, 5)
    assert len(base) == 0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", "not valid JSON"),
        ('{"schema": "other", "version": 1}', "not a babi case base"),
        (json.dumps({"schema": SCHEMA, "version": 99, "dimensions": 3, "cases": []}), "version 99 is newer"),
        (json.dumps({"schema": SCHEMA, "version": 1, "dimensions": 4, "cases": []}), "4 genes per case"),
        (
            json.dumps({"schema": SCHEMA, "version": 1, "dimensions": 3, "cases": [{"genes": [1, 2], "score": 1}]}),
            "case 0: field 'genes'",
        ),
        (
            json.dumps({"schema": SCHEMA, "version": 1, "dimensions": 3, "cases": [{"genes": [1, 2, 3], "score": 12}]}),
            "case 0: field 'score'",
        ),
    ],
)
def test_corrupt_or_future_files_are_errors_naming_the_file(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "cases.json"
    path.write_text(text)
    with pytest.raises(DesignError, match=match) as info:
        CaseBase.load(path, dimensions=3)
    assert str(path) in str(info.value)
    assert path.read_text() == text  # never overwritten or dropped


WRITER = r"""
import sys
from babi.design.cases import CaseBase
path, n = sys.argv[1], int(sys.argv[2])
base = CaseBase.load(path, dimensions=10)
print("ready", flush=True)
i = 0
while True:
    i += 1
    base.add([float(i % 11)] * 10, float(i % 11))
    if len(base) > n:
        base.remove(0)
"""


def test_a_killed_writer_leaves_the_old_or_the_new_file_never_a_torn_one(tmp_path: Path) -> None:
    path = tmp_path / "cases.json"
    # a file of ~100 kB, so each write takes a while
    CaseBase(10, [Case((float(k % 11),) * 10, float(k % 11)) for k in range(600)]).save(path)
    rng = random.Random(1234)
    kills = 0
    sizes = set()
    for _ in range(10):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path), "600"], stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout is not None
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(rng.uniform(0.0, 0.15))
            os.kill(proc.pid, signal.SIGKILL)
            kills += 1
        finally:
            proc.wait(timeout=10)
        base = CaseBase.load(path, dimensions=10)  # must parse: old or new, complete
        assert list(path.parent.glob(".cases.json.*.tmp")) == [], "the killed writer's temp file is still there"
        # each kill can leave one extra case (killed between an add and its remove)
        assert 600 <= len(base) <= 601 + kills
        assert all(len(set(c.genes)) == 1 and c.score == c.genes[0] for c in base)
        sizes.add(path.stat().st_size)
    assert kills == 10
    assert len(sizes) > 1, "the writer never got to replace the file; the test proved nothing"


def test_a_live_writers_temp_file_is_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "cases.json"
    CaseBase(10).save(path)
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        mine = tmp_path / f".cases.json.{live.pid}.abcd.tmp"
        mine.write_text("half")
        dead = tmp_path / ".cases.json.999999999.efgh.tmp"
        dead.write_text("half")
        CaseBase.load(path, dimensions=10)
        assert mine.exists() and not dead.exists()
    finally:
        live.kill()
        live.wait()
