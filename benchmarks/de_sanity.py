"""Is babi's DE/rand/1/bin a textbook DE? Compare it with scipy's on the same settings.

Both run DE/rand/1/bin with NP 10 at D 10, F 0.5, CR 0.5, per-generation (deferred) updating,
uniform random init, no polishing, over 25 seeds each:

- sphere (D 10, bounds +-5.12): median number of evaluations until one reaches 1e-3;
- Rastrigin (D 10, bounds +-5.12): median best value after 20,000 evaluations.

Evaluations are counted the same way for both (a wrapper around the objective), initial
population included. Target: ours / scipy's within 15% on both.

    python benchmarks/de_sanity.py [--seeds 25] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from babi.design.de import Bounds, DEConfig, minimize

DIMENSIONS = 10
BOUNDS = [(-5.12, 5.12)] * DIMENSIONS
SPHERE_TARGET = 1e-3
SPHERE_BUDGET = 50_000
RASTRIGIN_BUDGET = 20_000


def sphere(x: np.ndarray) -> float:
    return float(np.dot(x, x))


def rastrigin(x: np.ndarray) -> float:
    return float(10.0 * len(x) + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x)))


class Counted:
    """Counts evaluations and remembers the best value so far and when a target was reached."""

    def __init__(self, func: Callable[[np.ndarray], float], *, target: float | None = None, budget: int | None = None):
        self.func = func
        self.target = target
        self.budget = budget
        self.count = 0
        self.best = np.inf
        self.best_at_budget = np.inf
        self.reached: int | None = None

    def __call__(self, x: np.ndarray) -> float:
        value = self.func(np.asarray(x, dtype=float))
        self.count += 1
        self.best = min(self.best, value)
        if self.budget is None or self.count <= self.budget:
            self.best_at_budget = self.best
        if self.reached is None and self.target is not None and value <= self.target:
            self.reached = self.count
        return value


class _Stop(Exception):
    pass


def run_scipy(counted: Counted, seed: int, max_generations: int) -> None:
    def stop_when_done(*_args: object, **_kwargs: object) -> bool:
        done = counted.reached is not None or (counted.budget is not None and counted.count >= counted.budget)
        return bool(done)

    differential_evolution(
        counted,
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
        maxiter=max_generations,
        seed=seed,
        callback=stop_when_done,
    )


def run_ours(counted: Counted, seed: int, max_evaluations: int) -> None:
    minimize(
        counted,
        Bounds.of(BOUNDS),
        config=DEConfig(population=10, f=0.5, cr=0.5),
        seed=seed,
        max_evaluations=max_evaluations,
        target=counted.target,
    )


@dataclass
class Comparison:
    """One measure per seed for each implementation; `None` marks a run that never reached the
    target (with NP 10 at D 10 about half the runs of either DE stagnate on the sphere)."""

    function: str
    measure: str
    ours: list[float | None]
    scipy: list[float | None]

    @staticmethod
    def _ok(values: list[float | None]) -> list[float]:
        return [v for v in values if v is not None]

    @property
    def ours_median(self) -> float:
        return float(np.median(self._ok(self.ours)))

    @property
    def scipy_median(self) -> float:
        return float(np.median(self._ok(self.scipy)))

    @property
    def ratio(self) -> float:
        """Ours / scipy's median (over the runs that reached the target, for the sphere)."""
        return self.ours_median / self.scipy_median

    def ratio_interval(self, *, rounds: int = 2000, seed: int = 0) -> tuple[float, float]:
        """A 90% bootstrap interval of the ratio of medians: how much 25 seeds can tell."""
        rng = np.random.default_rng(seed)
        a, b = np.array(self._ok(self.ours)), np.array(self._ok(self.scipy))
        ratios = [
            np.median(rng.choice(a, len(a))) / np.median(rng.choice(b, len(b))) for _ in range(rounds)
        ]
        lo, hi = np.percentile(ratios, [5, 95])
        return float(lo), float(hi)

    def summary(self) -> dict[str, object]:
        lo, hi = self.ratio_interval()
        return {
            "measure": self.measure,
            "ours_median": self.ours_median,
            "scipy_median": self.scipy_median,
            "ratio": self.ratio,
            "ratio_90ci": [lo, hi],
            "within_15pct": abs(self.ratio - 1.0) <= 0.15,
            "ours_reached": len(self._ok(self.ours)),
            "scipy_reached": len(self._ok(self.scipy)),
            "runs": len(self.ours),
        }

    def as_dict(self) -> dict[str, object]:
        return {**self.summary(), "ours": self.ours, "scipy": self.scipy}


def compare(seeds: int, *, show: Callable[[str], None] = lambda s: None) -> dict[str, Comparison]:
    sphere_cmp = Comparison("sphere", f"evaluations to reach {SPHERE_TARGET:g} (runs that reached it)", [], [])
    rastrigin_cmp = Comparison("rastrigin", f"best value after {RASTRIGIN_BUDGET} evaluations", [], [])
    total = 4 * seeds
    done = 0
    for seed in range(seeds):
        for name in ("ours", "scipy"):
            c = Counted(sphere, target=SPHERE_TARGET, budget=SPHERE_BUDGET)
            if name == "ours":
                run_ours(c, seed, SPHERE_BUDGET)
            else:
                run_scipy(c, seed, SPHERE_BUDGET // 10)
            getattr(sphere_cmp, name).append(None if c.reached is None else float(c.reached))
            done += 1
            what = f"{c.reached} evaluations" if c.reached else f"stagnated at {c.best:.2e} after {c.count} evaluations"
            show(f"[{done}/{total}] sphere    seed {seed:2d} {name:5s}: {what}")
        for name in ("ours", "scipy"):
            c = Counted(rastrigin, budget=RASTRIGIN_BUDGET)
            if name == "ours":
                run_ours(c, seed, RASTRIGIN_BUDGET)
            else:
                run_scipy(c, seed, RASTRIGIN_BUDGET // 10)
            getattr(rastrigin_cmp, name).append(float(c.best_at_budget))
            done += 1
            show(f"[{done}/{total}] rastrigin seed {seed:2d} {name:5s}: best {c.best_at_budget:.3f} after {min(c.count, RASTRIGIN_BUDGET)} evaluations")
    return {"sphere": sphere_cmp, "rastrigin": rastrigin_cmp}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=25)
    parser.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    args = parser.parse_args(argv)
    results = compare(args.seeds, show=lambda s: print(s, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps({name: c.as_dict() for name, c in results.items()}, indent=2))
    else:
        for name, c in results.items():
            d = c.summary()
            flag = "within 15%" if d["within_15pct"] else "OUTSIDE 15%"
            lo, hi = d["ratio_90ci"]  # type: ignore[misc]
            print(
                f"{name:9s} {c.measure}: ours median {c.ours_median:.4g} ({d['ours_reached']}/{d['runs']} runs), "
                f"scipy median {c.scipy_median:.4g} ({d['scipy_reached']}/{d['runs']} runs), "
                f"ratio {c.ratio:.3f} [{flag}], 90% bootstrap interval {lo:.2f}..{hi:.2f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
