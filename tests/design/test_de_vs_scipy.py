"""Fed scipy's random numbers, our DE makes scipy's runs: the two are one algorithm.

scipy's solver draws from the Generator it is given in this order: the initial population,
then per generation the three indices per target (shuffling one persistent index array and
dropping the target), the forced genes, the crossover draws and one redraw per gene out of
bounds. Ours draws in the same order from the same Generator, except for the indices: it asks
`choice` for three of the others. `ScipyIndexOrder` answers that `choice` the way scipy's
`_select_samples` picks them, from the same stream, so both runs see the same numbers.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import differential_evolution

from babi.design.de import Bounds, DEConfig, minimize

D = 10
BOUNDS = [(-5.12, 5.12)] * D


class ScipyIndexOrder(np.random.Generator):
    order: np.ndarray

    def choice(self, a, size=None, replace=True, p=None, axis=0, shuffle=True):  # type: ignore[override]
        others = np.asarray(a)
        target = next(i for i in range(len(others) + 1) if i not in others)
        self.shuffle(self.order)
        picked = self.order[:6]  # scipy takes 5 + 1 so that 5 remain without the target
        return picked[picked != target][:size]


def _scipy_order(seed: int, size: int) -> ScipyIndexOrder:
    rng = ScipyIndexOrder(np.random.PCG64(seed))
    rng.order = np.arange(size)
    return rng


def rastrigin(x: np.ndarray) -> float:
    return float(10.0 * len(x) + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x)))


def sphere(x: np.ndarray) -> float:
    return float(np.dot(x, x))


class Trace:
    def __init__(self, func):
        self.func = func
        self.values: list[float] = []

    def __call__(self, x: np.ndarray) -> float:
        value = self.func(np.asarray(x, dtype=float))
        self.values.append(value)
        return value


def _scipy_run(func, seed: int, generations: int) -> Trace:
    trace = Trace(func)
    differential_evolution(
        trace,
        BOUNDS,
        strategy="rand1bin",
        popsize=1,
        mutation=0.5,
        recombination=0.5,
        updating="deferred",
        init="random",
        polish=False,
        tol=0,
        atol=0,
        maxiter=generations,
        rng=np.random.default_rng(seed),
    )
    return trace


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_random_numbers_give_scipys_evaluations(seed: int) -> None:
    generations = 150  # 1,510 evaluations, before the population shrinks to rounding-error size
    theirs = _scipy_run(rastrigin, seed, generations)
    config = DEConfig(population=10, f=0.5, cr=0.5)
    ours = Trace(rastrigin)
    result = minimize(
        ours, Bounds.of(BOUNDS), config=config, seed=_scipy_order(seed, 10), max_evaluations=10 * (generations + 1)
    )
    assert result.evaluations == len(theirs.values) == 1510
    # the same points up to the rounding of scipy's scaling to [0, 1] and back
    assert np.allclose(ours.values, theirs.values, rtol=1e-9, atol=1e-9)
    assert min(ours.values) == pytest.approx(min(theirs.values), rel=1e-9)
    # with our own way of picking indices the same stream gives another run from gen 1 on
    other = Trace(rastrigin)
    minimize(other, Bounds.of(BOUNDS), config=config, seed=seed, max_evaluations=1510)
    assert np.allclose(other.values[:10], theirs.values[:10], rtol=1e-9)
    assert not np.allclose(other.values[10:], theirs.values[10:], rtol=1e-3)


def test_same_random_numbers_give_scipys_sphere_run_to_the_target() -> None:
    seed, target = 5, 1e-3
    theirs = Trace(sphere)

    def reached(intermediate_result) -> bool:
        return min(theirs.values) <= target

    res = differential_evolution(
        theirs,
        BOUNDS,
        strategy="rand1bin",
        popsize=1,
        mutation=0.5,
        recombination=0.5,
        updating="deferred",
        init="random",
        polish=False,
        tol=0,
        atol=0,
        maxiter=1000,
        rng=np.random.default_rng(seed),
        callback=reached,
    )
    ours = Trace(sphere)
    result = minimize(ours, Bounds.of(BOUNDS), seed=_scipy_order(seed, 10), max_evaluations=10_000, target=target)
    first = next(n for n, v in enumerate(theirs.values, 1) if v <= target)
    assert result.stop == "target"
    assert result.evaluations_to_target == first
    assert result.evaluations == len(theirs.values) == res.nfev
    assert np.allclose(result.x, res.x, rtol=1e-9, atol=1e-12)
    assert result.fun == pytest.approx(res.fun, rel=1e-9)


def test_the_distribution_criterion_accepts_scipy_and_tells_another_de_apart() -> None:
    """The benchmark's criterion (benchmarks/de_sanity.py) on a shorter budget: 200 seeds of
    Rastrigin best values after 500 evaluations from ours, scipy's and ours with CR 0.9."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import de_sanity

    def best(run, seed: int) -> float:  # type: ignore[no-untyped-def]
        counted = de_sanity.Counted(de_sanity.rastrigin, budget=500)
        run(counted, seed)
        return float(counted.best_at_budget)

    seeds = range(2000, 2200)
    ours = [best(de_sanity.RUNNERS["ours"], s) for s in seeds]
    theirs = [best(de_sanity.RUNNERS["scipy"], s) for s in seeds]
    other = [best(de_sanity.RUNNERS["variant"], s) for s in seeds]
    same = de_sanity.same_distribution("rastrigin", ours, theirs)
    assert same.passed, same
    apart = de_sanity.same_distribution("rastrigin", other, theirs)
    assert not apart.passed and min(apart.mannwhitney_p, apart.ks_p) < 1e-3, apart
