"""The Fig. 46 search: runs on its own with eq. 1, yields to every operation of the person."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from babi.design.autosearch import AutoSearch, SearchConfig, SearchState
from babi.design.cases import CaseBase
from babi.design.session import DesignSession
from babi.errors import DesignError

PACE = 0.01
TARGET = (8, 2, 7, 3, 9, 1, 4, 6, 5, 5)


def searcher(tmp_path: Path | None = None, *, seed: int = 1, resume_after_s: float | None = None) -> AutoSearch:
    log = tmp_path / "session.jsonl" if tmp_path is not None else None
    session = DesignSession(seed=seed, cases=CaseBase(10), log=log)
    return AutoSearch(session, SearchConfig(pace_s=PACE, resume_after_s=resume_after_s))


async def until(predicate: Callable[[], bool], *, timeout: float = 5.0) -> None:
    async with asyncio.timeout(timeout):
        while not predicate():
            await asyncio.sleep(PACE / 2)


async def test_no_cases_no_search() -> None:
    search = searcher()
    assert search.step() is False
    async with search:
        search.start_search()
        assert search.state is SearchState.NO_CASES
        await asyncio.sleep(20 * PACE)
        assert search.generations == 0 and search.session.generation == 0
        search.add_suggestion(TARGET, 9)  # the first case
        search.start_search()  # the add was an operation: switch on again
        await until(lambda: search.generations >= 3)
    assert search.state is SearchState.RUNNING


async def test_runs_at_its_pace_while_the_person_does_nothing(tmp_path: Path) -> None:
    search = searcher(tmp_path)
    search.add_suggestion(TARGET, 9)
    loop = asyncio.get_running_loop()
    async with search:
        search.start_search()
        t0 = loop.time()
        await until(lambda: search.generations >= 10)
        elapsed = loop.time() - t0
    assert elapsed >= 9 * PACE  # paced, not as fast as it can
    assert search.session.generation == search.generations
    records = [json.loads(line) for line in (tmp_path / "session.jsonl").read_text().splitlines()]
    steps = [r for r in records if r["action"] in ("evolve", "select")]
    assert steps and all(r["by"] == "search" for r in steps)
    again = DesignSession.replay(tmp_path / "session.jsonl")
    assert np.array_equal(again.parents, search.session.parents)
    assert np.array_equal(again.children, search.session.children)  # type: ignore[arg-type]


OPERATIONS: dict[str, Callable[[AutoSearch], object]] = {
    "stop": lambda s: s.stop_search(),
    "pick": lambda s: s.pick(0, "child"),
    "evolve": lambda s: s.evolve(),
    "select": lambda s: s.select(),
    "edit chromosome": lambda s: s.edit((1, "parent"), [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]),
    "edit score": lambda s: s.score((2, "child"), 4),
    "add case": lambda s: s.add_case((3, "parent"), 6),
    "re-evaluate case": lambda s: s.rescore_case(0, 7),
    "remove case": lambda s: s.remove_case(1),
    "reset": lambda s: s.reset(),
}


@pytest.mark.parametrize("name", sorted(OPERATIONS))
async def test_every_operation_takes_over_at_once(name: str) -> None:
    search = searcher(resume_after_s=None)
    search.add_suggestion(TARGET, 9)
    search.add_suggestion((0,) * 10, 1)
    async with search:
        search.start_search()
        await until(lambda: search.generations >= 3)
        OPERATIONS[name](search)
        taken = search.generations
        assert search.state is (SearchState.OFF if name == "stop" else SearchState.YIELDED)
        await asyncio.sleep(30 * PACE)
        assert search.generations == taken, f"the search went on after {name}"
        if name != "stop":
            search.start_search()  # the person hands back
            await until(lambda: search.generations >= taken + 3)


async def test_resumes_by_itself_after_the_person_is_idle() -> None:
    search = searcher(resume_after_s=0.2)
    search.add_suggestion(TARGET, 9)
    loop = asyncio.get_running_loop()
    async with search:
        search.start_search()
        await until(lambda: search.generations >= 2)
        search.score((0, "parent"), 5)
        t_op, taken = loop.time(), search.generations
        await until(lambda: search.generations > taken)
        assert loop.time() - t_op >= 0.2
        assert search.state is SearchState.RUNNING


async def test_pending_picks_are_honoured_by_the_next_generation() -> None:
    search = searcher(resume_after_s=0.0)
    search.add_suggestion(TARGET, 9)
    search.evolve()
    child = search.session.children[4].copy()  # type: ignore[index]
    search.pick(4, "child")
    assert search.step()
    assert np.array_equal(search.session.parents[4], child)
    assert search.picks == {}


def test_eq1_estimate_decides_every_pair_the_search_selects(tmp_path: Path) -> None:
    search = searcher(tmp_path, seed=5)
    search.add_suggestion(TARGET, 10)
    search.add_suggestion((0, 10, 0, 10, 0, 10, 0, 10, 0, 10), 2)
    session = search.session
    session.evolve(by="search")
    distances = []
    for _ in range(40):
        pairs = session.pairs()
        points = [c.genes.values for pair in pairs for c in pair if c is not None] + [c.genes for c in session.cases]
        dmax = max(float(np.linalg.norm(np.subtract(a, b))) for a in points for b in points)
        expected = []
        for parent, child in pairs:
            assert child is not None
            est = []
            for cand in (parent, child):
                d = [float(np.linalg.norm(np.subtract(cand.genes.values, c.genes))) for c in session.cases]
                k = int(np.argmin(d))
                est.append((dmax - d[k]) / dmax * session.cases[k].score)  # thesis eq. 1
            assert (parent.estimate, child.estimate) == pytest.approx(tuple(est))
            expected.append("child" if est[1] >= est[0] else "parent")
        search.step()
        record = json.loads((tmp_path / "session.jsonl").read_text().splitlines()[-2])
        assert record["action"] == "select" and record["by"] == "search"
        assert [w for w, _ in record["decisions"]] == expected
        assert {r for _, r in record["decisions"]} == {"estimate"}
        distances.append(np.mean([np.linalg.norm(np.subtract(p, TARGET)) for p in np.rint(session.parents)]))
    assert distances[-1] < 0.5 * distances[0]  # the estimate pulls the population to the good case


def test_suggestions_are_the_best_estimates_that_are_not_cases() -> None:
    search = searcher(seed=3)
    search.add_suggestion(TARGET, 10)
    for _ in range(15):
        search.step()
    found = search.suggestions(4)
    assert len(found) == 4
    estimates = [s.estimate for s in found]
    assert estimates == sorted(estimates, reverse=True)
    cases = {c.genes for c in search.session.cases}
    assert all(tuple(float(v) for v in s.genes.values) not in cases for s in found)
    dmax = search.session.dmax()
    for s in found:
        assert s.estimate == pytest.approx(search.session.cases.estimate(s.genes.values, dmax))


async def test_fast_forward_runs_at_once_and_an_operation_ends_it() -> None:
    search = searcher()
    search.add_suggestion(TARGET, 9)
    assert await search.fast_forward(25) == 25
    assert search.generations == 25

    async def operate() -> None:
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        search.score((0, "parent"), 3)

    done, _ = await asyncio.gather(search.fast_forward(5000), operate())
    assert 0 < done < 5000
    with pytest.raises(DesignError, match="1..10000"):
        await search.fast_forward(0)


def test_bad_operations_are_clear_errors() -> None:
    search = searcher()
    with pytest.raises(DesignError, match="evolve first"):
        search.pick(0, "child")
    search.evolve()
    with pytest.raises(DesignError, match="pairs are 0..9"):
        search.pick(10, "child")
    with pytest.raises(DesignError, match="'parent' or 'child'"):
        search.pick(0, "left")
    with pytest.raises(DesignError, match="pace"):
        SearchConfig(pace_s=-1)
