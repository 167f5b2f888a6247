from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import differential_evolution

from babi.design.de import (
    Bounds,
    DEConfig,
    initial_population,
    make_children,
    minimize,
    mutant_indices,
    round_genes,
)
from babi.errors import DesignError

B10 = Bounds.uniform(10, 0, 10)


def test_mutant_indices_are_distinct_and_never_the_target() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        picks = mutant_indices(rng, 10)
        for i, row in enumerate(picks):
            assert len(set(row.tolist())) == 3
            assert i not in row


def test_uniform_initialization_fills_the_bounds() -> None:
    bounds = Bounds.of([(0, 1), (-5, 5), (100, 101)])
    pop = initial_population(np.random.default_rng(0), bounds, 2000)
    assert pop.shape == (2000, 3)
    assert np.all(pop >= bounds.lo) and np.all(pop <= bounds.hi)
    # uniform: means near the centres, spread near (hi-lo)/sqrt(12)
    assert np.allclose(pop.mean(axis=0), [0.5, 0.0, 100.5], atol=0.05 * (bounds.hi - bounds.lo))
    assert np.allclose(pop.std(axis=0), (bounds.hi - bounds.lo) / np.sqrt(12), rtol=0.08)


def test_gaussian_initialization_centres_on_the_given_design() -> None:
    around = [2, 8, 5, 5, 5, 5, 5, 5, 5, 5]
    pop = initial_population(np.random.default_rng(0), B10, 4000, around=around, sigma=0.5)
    assert np.allclose(pop.mean(axis=0), around, atol=0.05)
    assert np.allclose(pop[:, 2:].std(axis=0), 0.5, rtol=0.08)
    with pytest.raises(DesignError, match="p2 = 11"):
        initial_population(np.random.default_rng(0), B10, 3, around=[1, 11, 1, 1, 1, 1, 1, 1, 1, 1])


def test_children_follow_rand1bin_crossover() -> None:
    rng = np.random.default_rng(3)
    parents = initial_population(rng, B10, 10)
    # CR = 0: exactly one gene (the forced one) comes from the mutant.
    kids = make_children(np.random.default_rng(4), parents, B10, DEConfig(cr=0.0, boundary="clip"))
    changed = (kids != parents).sum(axis=1)
    assert np.all(changed <= 1) and changed.sum() >= 8  # a clipped mutant gene may equal the parent's
    # CR = 1: every gene comes from the mutant x_r1 + F (x_r2 - x_r3).
    cfg = DEConfig(cr=1.0, f=0.5, boundary="clip")
    r = np.random.default_rng(5)
    kids = make_children(r, parents, B10, cfg)
    r = np.random.default_rng(5)
    picks = mutant_indices(r, 10)
    mutants = np.clip(parents[picks[:, 0]] + 0.5 * (parents[picks[:, 1]] - parents[picks[:, 2]]), 0, 10)
    assert np.allclose(kids, mutants)


def test_children_stay_in_bounds_with_both_rules() -> None:
    rng = np.random.default_rng(0)
    parents = initial_population(rng, B10, 10)
    for boundary in ("random", "clip"):
        for _ in range(30):
            kids = make_children(rng, parents, B10, DEConfig(f=2.0, cr=1.0, boundary=boundary))
            assert np.all(kids >= 0) and np.all(kids <= 10)


def test_a_seed_replays_the_same_children() -> None:
    def run(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        parents = initial_population(rng, B10, 10)
        return make_children(rng, parents, B10)

    assert np.array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_round_genes_gives_integers_inside_integer_bounds() -> None:
    assert round_genes([0.4, 9.6, 5.5, 4.5, -0.2, 10.4, 3, 7.49, 2.51, 1], B10) == (0, 10, 6, 4, 0, 10, 3, 7, 3, 1)


def test_minimize_solves_a_shifted_sphere() -> None:
    shift = np.linspace(-2, 2, 5)
    result = minimize(
        lambda x: float(np.sum((x - shift) ** 2)),
        [(-5, 5)] * 5,
        config=DEConfig(population=20),
        seed=1,
        max_evaluations=20_000,
        target=1e-6,
    )
    assert result.evaluations_to_target is not None
    assert result.fun <= 1e-6
    assert np.allclose(result.x, shift, atol=1e-2)
    # the generation in which the target was reached is finished, then it stops
    assert result.evaluations_to_target <= result.evaluations < result.evaluations_to_target + 20
    # the best-so-far trace only improves
    values = [v for _, v in result.best_by_evaluation]
    assert values == sorted(values, reverse=True)


def test_minimize_respects_the_budget_and_the_seed() -> None:
    f = lambda x: float(np.sum(np.abs(x)))  # noqa: E731
    a = minimize(f, [(-1, 1)] * 3, seed=4, max_evaluations=205)
    b = minimize(f, [(-1, 1)] * 3, seed=4, max_evaluations=205)
    assert a.evaluations == 200  # 10 initial + 19 generations of 10; a 20th would exceed 205
    assert a.generations == 19
    assert np.array_equal(a.x, b.x) and a.fun == b.fun


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"population": 3}, "at least 4"),
        ({"f": 0}, "F must be > 0"),
        ({"cr": 1.5}, "CR must be in"),
        ({"boundary": "wrap"}, "boundary"),
    ],
)
def test_bad_config_is_a_clear_error(kwargs: dict, match: str) -> None:
    with pytest.raises(DesignError, match=match):
        DEConfig(**kwargs)


def test_bad_bounds_are_a_clear_error() -> None:
    with pytest.raises(DesignError, match="gene 2"):
        Bounds.of([(0, 1), (3, 3)])
    with pytest.raises(DesignError, match="expected 10 genes"):
        B10.check([1, 2, 3])


def test_crossover_takes_cr_plus_the_forced_gene_from_the_mutant() -> None:
    # Wide bounds: no mutant gene is ever out of bounds, so every changed gene is a mutant gene.
    wide = Bounds.uniform(10, -1000, 1000)
    rng = np.random.default_rng(11)
    parents = initial_population(np.random.default_rng(12), Bounds.uniform(10, 0, 10), 10)
    changed = np.mean([(make_children(rng, parents, wide, DEConfig(cr=0.5)) != parents).mean() for _ in range(400)])
    # P(gene from mutant) = CR + (1 - CR) / D = 0.55; 40,000 genes give a standard error of 0.0025
    assert changed == pytest.approx(0.55, abs=0.01)


def test_out_of_bounds_mutant_genes_are_redrawn_uniformly_and_the_rest_kept() -> None:
    bounds = Bounds.uniform(10, 0, 10)
    parents = initial_population(np.random.default_rng(2), bounds, 10)
    cfg = DEConfig(f=1.5, cr=1.0, boundary="random")
    redrawn: list[np.ndarray] = []
    for seed in range(200):
        kids = make_children(np.random.default_rng(seed), parents, bounds, cfg)
        picks = mutant_indices(np.random.default_rng(seed), 10)  # the same first draws as make_children
        mutants = parents[picks[:, 0]] + 1.5 * (parents[picks[:, 1]] - parents[picks[:, 2]])
        out = (mutants < 0) | (mutants > 10)
        assert np.array_equal(kids[~out], mutants[~out])
        redrawn.append(kids[out])
    values = np.concatenate(redrawn)
    assert len(values) > 1000
    assert stats.kstest(values, stats.uniform(0, 10).cdf).pvalue > 0.01


def test_minimize_stops_like_scipy_when_every_parent_scores_the_same() -> None:
    # scipy with tol=0, atol=0 stops after the first generation in which the scores' std is 0.
    flat = lambda x: 1.0  # noqa: E731
    ours = minimize(flat, [(-1, 1)] * 5, seed=0, max_evaluations=1000)
    theirs = differential_evolution(  # NP = popsize * D = 10
        flat,
        [(-1, 1)] * 5,
        strategy="rand1bin",
        popsize=2,
        mutation=0.5,
        recombination=0.5,
        updating="deferred",
        init="random",
        polish=False,
        tol=0,
        atol=0,
        maxiter=100,
        rng=0,
    )
    assert ours.stop == "converged"
    assert ours.evaluations == theirs.nfev == 20  # 10 initial + one generation of 10


def test_minimize_reports_why_it_stopped() -> None:
    sphere = lambda x: float(np.dot(x, x))  # noqa: E731
    assert minimize(sphere, [(-1, 1)] * 3, seed=1, max_evaluations=100).stop == "budget"
    assert minimize(sphere, [(-1, 1)] * 3, seed=1, max_evaluations=10_000, target=1e-2).stop == "target"
    with pytest.raises(DesignError, match="tolerances"):
        minimize(sphere, [(-1, 1)] * 3, tol=-1.0)
