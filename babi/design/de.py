"""Differential evolution, DE/rand/1/bin (thesis 5.6, eqs. 2-5), as operators a person can drive.

The design tool does not own an objective function: a person (or the case base) decides each
parent/child pair. So the operators are separate functions over a numpy population, and
`minimize` is a plain non-interactive driver over the same operators, used to check that the
operators behave like a textbook DE (benchmarks/de_sanity.py compares it with scipy).

Every random draw comes from one `numpy.random.Generator`, so a seeded session replays exactly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, cast

import numpy as np

from babi.errors import DesignError

Boundary = Literal["random", "clip"]


@dataclass(frozen=True, slots=True)
class DEConfig:
    """Control parameters; the thesis' experiment used 10, 0.5, 0.5 (6.4).

    `boundary` says what happens to a mutant gene outside its bounds: ``"random"`` redraws it
    uniformly within the bounds (what scipy does), ``"clip"`` puts it on the bound.
    """

    population: int = 10
    f: float = 0.5
    cr: float = 0.5
    boundary: Boundary = "random"

    def __post_init__(self) -> None:
        if self.population < 4:
            raise DesignError(f"DE population must be at least 4 (rand/1 needs three others), got {self.population}")
        if not self.f > 0:
            raise DesignError(f"DE scale factor F must be > 0, got {self.f}")
        if not 0.0 <= self.cr <= 1.0:
            raise DesignError(f"DE crossover rate CR must be in [0, 1], got {self.cr}")
        if self.boundary not in ("random", "clip"):
            raise DesignError(f"DE boundary must be 'random' or 'clip', got {self.boundary!r}")


@dataclass(frozen=True, slots=True)
class Bounds:
    """Per-gene [low, high] bounds."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.low) != len(self.high) or not self.low:
            raise DesignError(f"bounds need as many lows as highs (got {len(self.low)} and {len(self.high)})")
        for i, (lo, hi) in enumerate(zip(self.low, self.high, strict=True)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise DesignError(f"bounds of gene {i + 1}: need finite low < high, got [{lo}, {hi}]")

    @classmethod
    def uniform(cls, dimensions: int, low: float, high: float) -> Bounds:
        return cls((float(low),) * dimensions, (float(high),) * dimensions)

    @classmethod
    def of(cls, pairs: Sequence[tuple[float, float]]) -> Bounds:
        return cls(tuple(float(p[0]) for p in pairs), tuple(float(p[1]) for p in pairs))

    @property
    def dimensions(self) -> int:
        return len(self.low)

    @property
    def lo(self) -> np.ndarray:
        return np.asarray(self.low, dtype=float)

    @property
    def hi(self) -> np.ndarray:
        return np.asarray(self.high, dtype=float)

    def check(self, genes: Sequence[float], *, what: str = "genes") -> np.ndarray:
        """`genes` as an array, or a DesignError naming the first gene out of bounds."""
        x = np.asarray(genes, dtype=float)
        if x.shape != (self.dimensions,):
            raise DesignError(f"{what}: expected {self.dimensions} genes, got {len(x)}")
        for i, value in enumerate(x):
            if not np.isfinite(value) or not self.low[i] <= value <= self.high[i]:
                raise DesignError(
                    f"{what}: gene p{i + 1} = {value} is outside its bounds [{self.low[i]:g}, {self.high[i]:g}]"
                )
        return x


def initial_population(
    rng: np.random.Generator,
    bounds: Bounds,
    size: int,
    *,
    around: Sequence[float] | None = None,
    sigma: float | Sequence[float] | None = None,
) -> np.ndarray:
    """Uniform in the bounds (eq. 3), or Gaussian around a given good design (thesis 5.6.1.2).

    The Gaussian draw is clipped into the bounds; `sigma` defaults to a tenth of each range.
    """
    lo, hi = bounds.lo, bounds.hi
    if around is None:
        drawn: np.ndarray = lo + rng.random((size, bounds.dimensions)) * (hi - lo)
        return drawn
    mean = bounds.check(around, what="initial design")
    spread = (hi - lo) / 10.0 if sigma is None else np.broadcast_to(np.asarray(sigma, dtype=float), mean.shape)
    if np.any(np.asarray(spread) <= 0):
        raise DesignError(f"Gaussian initialization needs sigma > 0, got {sigma}")
    pop = rng.normal(mean, spread, size=(size, bounds.dimensions))
    return np.clip(pop, lo, hi)


def mutant_indices(rng: np.random.Generator, size: int) -> np.ndarray:
    """For each target i, three distinct indices r1, r2, r3, all different from i (eq. 4)."""
    picks = np.empty((size, 3), dtype=np.intp)
    for i in range(size):
        others = np.delete(np.arange(size), i)
        picks[i] = rng.choice(others, size=3, replace=False)
    return picks


def make_children(
    rng: np.random.Generator, parents: np.ndarray, bounds: Bounds, config: DEConfig = DEConfig()
) -> np.ndarray:
    """One trial vector per parent: rand/1 mutation (eq. 4) then binomial crossover (eq. 5).

    The draws come in scipy's order (the three indices per target, the forced genes, the
    crossover draws, one redraw per gene out of bounds): with the same random numbers (and
    scipy's way of picking the indices) this makes scipy's trial vectors.
    """
    size, dims = parents.shape
    if size < 4:
        raise DesignError(f"DE needs at least 4 parents, got {size}")
    picks = mutant_indices(rng, size)
    mutants = parents[picks[:, 0]] + config.f * (parents[picks[:, 1]] - parents[picks[:, 2]])
    forced = rng.integers(0, dims, size=size)
    cross = rng.random((size, dims)) <= config.cr
    cross[np.arange(size), forced] = True
    trials = np.where(cross, mutants, parents)
    return _into_bounds(rng, trials, bounds, config.boundary)


def _into_bounds(rng: np.random.Generator, x: np.ndarray, bounds: Bounds, boundary: Boundary) -> np.ndarray:
    lo, hi = np.broadcast_to(bounds.lo, x.shape), np.broadcast_to(bounds.hi, x.shape)
    if boundary == "clip":
        clipped: np.ndarray = np.clip(x, lo, hi)
        return clipped
    out = (x < lo) | (x > hi)
    if out.any():
        x = x.copy()
        x[out] = lo[out] + rng.random(np.count_nonzero(out)) * (hi[out] - lo[out])
    return x


def round_genes(x: Sequence[float] | np.ndarray, bounds: Bounds | None = None) -> tuple[int, ...]:
    """The integers shown and edited (thesis 5.3); kept within integer bounds if given."""
    r = np.rint(np.asarray(x, dtype=float))
    if bounds is not None:
        r = np.clip(r, np.ceil(bounds.lo), np.floor(bounds.hi))
    return tuple(int(v) for v in r)


StopReason = Literal["budget", "target", "converged", "collapsed"]


@dataclass(slots=True)
class MinimizeResult:
    x: np.ndarray
    fun: float
    evaluations: int
    generations: int
    evaluations_to_target: int | None = None
    best_by_evaluation: list[tuple[int, float]] = field(default_factory=list)
    stop: StopReason = "budget"


def _best_first(parents: np.ndarray, scores: np.ndarray) -> None:
    """Swap the best parent into row 0, as scipy's solver does after every generation.

    rand/1 picks rows uniformly, so the order changes no distribution; it only makes a run fed
    scipy's random numbers the very run scipy makes (tests/design/test_de_vs_scipy.py).
    """
    i = int(np.argmin(scores))
    parents[[0, i]] = parents[[i, 0]]
    scores[[0, i]] = scores[[i, 0]]


def minimize(
    func: Callable[[np.ndarray], float],
    bounds: Bounds | Sequence[tuple[float, float]],
    *,
    config: DEConfig = DEConfig(),
    seed: int | np.random.Generator | None = None,
    max_evaluations: int = 10_000,
    target: float | None = None,
    around: Sequence[float] | None = None,
    tol: float = 0.0,
    atol: float = 0.0,
    progress: Callable[[int, float], None] | None = None,
) -> MinimizeResult:
    """Non-interactive DE with greedy pairwise selection (a child replaces its parent if not worse).

    Updating is per generation (all children come from the same parents), like the paired
    comparison the user sees. After each generation it stops when the next one would exceed
    `max_evaluations` (initial population included); when an evaluation of that generation
    reached `target` (`evaluations_to_target` is that evaluation's number); or, with scipy's
    convergence rule, when the parents' scores have ``std <= atol + tol * |mean|``. With both 0
    (the default, and scipy's ``tol=0``) that means every parent scores the same: a population
    shrunk into one flat spot, whose children can no longer improve it measurably. It also
    stops when the parents are all identical (their std can be a rounding error above 0).
    """
    if not (tol >= 0 and atol >= 0):
        raise DesignError(f"DE tolerances must be >= 0, got tol={tol}, atol={atol}")
    b = bounds if isinstance(bounds, Bounds) else Bounds.of(bounds)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    evaluations = 0
    best = np.inf
    reached: int | None = None
    trace: list[tuple[int, float]] = []

    def evaluate(x: np.ndarray) -> float:
        nonlocal evaluations, best, reached
        value = float(func(x))
        evaluations += 1
        if value < best:
            best = value
            trace.append((evaluations, value))
        if reached is None and target is not None and value <= target:
            reached = evaluations
        return value

    parents = initial_population(rng, b, config.population, around=around)
    scores = np.array([evaluate(p) for p in parents])
    _best_first(parents, scores)
    generations = 0
    stop: StopReason = "budget" if reached is None else "target"
    while reached is None and evaluations + config.population <= max_evaluations:
        children = make_children(rng, parents, b, config)
        child_scores = np.array([evaluate(c) for c in children])
        better = child_scores <= scores
        parents = np.where(better[:, None], children, parents)
        scores = np.where(better, child_scores, scores)
        _best_first(parents, scores)
        generations += 1
        if progress is not None:
            progress(evaluations, best)
        if cast("int | None", reached) is not None:  # set by evaluate(), which mypy cannot see
            stop = "target"
            break
        if np.std(scores) <= atol + tol * abs(np.mean(scores)):
            stop = "converged"
            break
        if np.all(parents == parents[0]):
            stop = "collapsed"  # every child would equal its parent from now on
            break
    i = int(np.argmin(scores))
    return MinimizeResult(
        x=parents[i].copy(),
        fun=float(scores[i]),
        evaluations=evaluations,
        generations=generations,
        evaluations_to_target=reached,
        best_by_evaluation=trace,
        stop=stop,
    )
