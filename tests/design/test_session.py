from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from babi.design.cases import CaseBase
from babi.design.session import DesignSession
from babi.errors import DesignError


def test_evolve_makes_a_child_per_parent_and_select_needs_children() -> None:
    s = DesignSession(seed=1)
    with pytest.raises(DesignError, match="evolve first"):
        s.select()
    children = s.evolve()
    assert len(children) == 10
    assert all(c.slot.side == "child" for c in children)
    pairs = s.pairs()
    assert all(child is not None for _, child in pairs)
    assert all(0 <= g <= 10 for c in children for g in c.genes.values)


def test_user_picks_win_and_unpicked_pairs_with_no_information_keep_the_parent() -> None:
    s = DesignSession(seed=2)
    before = s.parents.copy()
    s.evolve()
    children = s.children.copy()  # type: ignore[union-attr]
    decisions = s.select({0: "child", 1: "parent"})
    assert (decisions[0].winner, decisions[0].reason) == ("child", "user")
    assert (decisions[1].winner, decisions[1].reason) == ("parent", "user")
    assert all((d.winner, d.reason) == ("parent", "kept") for d in decisions[2:])
    assert np.array_equal(s.parents[0], children[0])
    assert np.array_equal(s.parents[1:], before[1:])
    assert s.generation == 1 and s.children is None


def test_scores_decide_unpicked_pairs_and_carry_over() -> None:
    s = DesignSession(seed=3)
    s.evolve()
    s.score((0, "parent"), 3)
    s.score((0, "child"), 8)
    s.score((1, "parent"), 9)
    s.score((1, "child"), 2)
    s.score((2, "parent"), 5)
    s.score((2, "child"), 5)  # a tie: the child (DE's "not worse")
    d = s.select()
    assert [(x.winner, x.reason) for x in d[:3]] == [("child", "score"), ("parent", "score"), ("child", "score")]
    assert s.parent_scores[:3] == [8.0, 9.0, 5.0]


def test_the_case_base_estimate_decides_when_nobody_scored() -> None:
    cases = CaseBase(10)
    s = DesignSession(seed=4, cases=cases)
    s.evolve()
    target = [10] * 10
    cases.add(target, 10)
    pairs = s.pairs()
    dmax = s.dmax()
    d = s.select()
    for (parent, child), decision in zip(pairs, d, strict=True):
        assert decision.reason == "estimate"
        dp = np.linalg.norm(np.array(parent.genes.values) - target)
        dc = np.linalg.norm(np.array(child.genes.values) - target)
        assert parent.estimate == pytest.approx((dmax - dp) / dmax * 10)
        assert decision.winner == ("child" if dc <= dp else "parent")


def test_dmax_spans_parents_children_and_cases() -> None:
    cases = CaseBase(10)
    s = DesignSession(seed=5, cases=cases)
    s.evolve()
    far = [0] * 10
    cases.add(far, 4)
    points = [c.genes.values for pair in s.pairs() for c in pair if c is not None] + [tuple(far)]
    want = max(np.linalg.norm(np.subtract(a, b)) for a in points for b in points)
    assert s.dmax() == pytest.approx(want)


def test_add_case_stores_the_rounded_design_and_scores_it(tmp_path: Path) -> None:
    path = tmp_path / "cases.json"
    s = DesignSession(seed=6, cases=CaseBase.load(path))
    s.evolve()
    index = s.add_case((3, "child"), 7.5)
    shown = s.candidate((3, "child"))
    assert shown.score == 7.5
    saved = CaseBase.load(path)
    assert saved[index].genes == tuple(float(v) for v in shown.genes.values)
    assert saved[index].score == 7.5


def test_edit_sets_genes_and_with_a_score_becomes_a_case() -> None:
    s = DesignSession(seed=7)
    s.score((0, "parent"), 6)
    s.edit((0, "parent"), [1, 2, 3, 4, 5, 6, 7, 8, 9, 10])
    c = s.candidate((0, "parent"))
    assert c.genes.values == (1, 2, 3, 4, 5, 6, 7, 8, 9, 10)
    assert c.score is None and len(s.cases) == 0
    s.edit((0, "parent"), [0] * 10, score=9)
    assert s.candidate((0, "parent")).score == 9
    assert [(case.genes, case.score) for case in s.cases] == [((0.0,) * 10, 9.0)]
    with pytest.raises(DesignError, match="p3"):
        s.edit((1, "parent"), [0, 0, 11, 0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(DesignError, match="there is no child 1"):
        s.edit((1, "child"), [0] * 10)


def test_reset_draws_a_new_population_and_keeps_the_cases() -> None:
    s = DesignSession(seed=8)
    s.evolve()
    s.add_case((0, "child"), 5)
    before = s.parents.copy()
    s.reset()
    assert not np.array_equal(before, s.parents)
    assert s.children is None and s.generation == 0 and len(s.cases) == 1
    assert s.parent_scores == [None] * 10


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda s: s.select({10: "child"}), "pairs are 0..9"),
        (lambda s: s.select({0: "left"}), "'parent' or 'child'"),
        (lambda s: s.score((0, "parent"), 12), "score of parent 0"),
        (lambda s: s.score((0, "middle"), 1), "'parent' or 'child'"),
        (lambda s: s.score((-1, "parent"), 1), "no pair -1"),
    ],
)
def test_bad_requests_are_clear_errors(call, match: str) -> None:  # type: ignore[no-untyped-def]
    s = DesignSession(seed=9)
    s.evolve()
    with pytest.raises(DesignError, match=match):
        call(s)


def _drive(s: DesignSession) -> None:
    s.evolve()
    s.score((1, "child"), 6)
    s.select({0: "child", 4: "parent"})
    s.evolve()
    s.add_case((2, "child"), 8)
    s.select()
    s.edit((5, "parent"), [5] * 10, score=4)
    s.rescore_case(0, 9)
    s.evolve()
    s.select()
    s.reset()
    s.evolve()
    s.select({9: "child"})


def test_every_action_is_logged_with_its_time_and_the_session_replays(tmp_path: Path) -> None:
    log = tmp_path / "session.jsonl"
    s = DesignSession(seed=11, log=log, name="pleasure")
    _drive(s)
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert [r["action"] for r in records] == [
        "start",
        "evolve",
        "score",
        "select",
        "evolve",
        "add_case",
        "select",
        "edit",
        "rescore_case",
        "evolve",
        "select",
        "reset",
        "evolve",
        "select",
    ]
    times = [r["t"] for r in records]
    assert times == sorted(times) and all(isinstance(t, float) for t in times)
    again = DesignSession.replay(log)
    assert np.array_equal(again.parents, s.parents)
    assert [(c.genes, c.score) for c in again.cases] == [(c.genes, c.score) for c in s.cases]


def test_replay_notices_a_log_that_does_not_match(tmp_path: Path) -> None:
    log = tmp_path / "session.jsonl"
    _drive(DesignSession(seed=12, log=log))
    lines = log.read_text().splitlines()
    first_select = next(i for i, line in enumerate(lines) if '"action":"select"' in line)
    record = json.loads(lines[first_select])
    record["parents"][3][0] += 0.25
    lines[first_select] = json.dumps(record)
    log.write_text("\n".join(lines) + "\n")
    with pytest.raises(DesignError, match=f"line {first_select + 1}: replay diverged"):
        DesignSession.replay(log)


def test_gaussian_start_around_a_design() -> None:
    s = DesignSession(seed=13, around=[2] * 10, sigma=0.3)
    assert np.all(np.abs(s.parents - 2) < 1.5)
