"""Is babi's DE/rand/1/bin a textbook DE? Compare it with scipy's on the same settings.

Both run DE/rand/1/bin with NP 10 at D 10, F 0.5, CR 0.5, per-generation (deferred) updating,
uniform random init, no polishing, over 25 seeds each:

- sphere (D 10, bounds +-5.12): median number of evaluations until one reaches 1e-3;
- Rastrigin (D 10, bounds +-5.12): median best value after 20,000 evaluations.

Evaluations are counted the same way for both (a wrapper around the objective), initial
population included. Target: ours / scipy's within 15% on both.

With `--compare-seeds N` it also runs N further seeds of each (seeds 1000.., independent of the
first ones) and compares the two distributions: Mann-Whitney U and two-sample Kolmogorov-Smirnov
p-values on the Rastrigin best values and on the sphere evaluation counts, Fisher's exact test on
how many sphere runs reached 1e-3, how often two 25-seed samples drawn from the pooled values
give a ratio of medians outside 15%, and a PNG of both distributions (docs/img/de_vs_scipy.png).

    python benchmarks/de_sanity.py [--seeds 25] [--compare-seeds 200] [--png PATH] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats
from scipy.optimize import differential_evolution

from babi.design.de import Bounds, DEConfig, minimize

DIMENSIONS = 10
BOUNDS = [(-5.12, 5.12)] * DIMENSIONS
SPHERE_TARGET = 1e-3
SPHERE_BUDGET = 50_000
RASTRIGIN_BUDGET = 20_000
COMPARE_FIRST_SEED = 1000
DEFAULT_PNG = Path(__file__).resolve().parent.parent / "docs" / "img" / "de_vs_scipy.png"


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
        tol=0.0,
        atol=0.0,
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
        ratios = [np.median(rng.choice(a, len(a))) / np.median(rng.choice(b, len(b))) for _ in range(rounds)]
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

    def distribution_tests(self, *, subsample: int = 25, rounds: int = 4000, seed: int = 0) -> dict[str, object]:
        """Are ours and scipy's values one distribution? And what would a `subsample`-seed ratio do?

        The last figure draws two `subsample`-run samples (with replacement) from the pooled runs
        of both, i.e. from one distribution by construction, and counts how often their ratio of
        medians (over the runs that reached the target) is more than 15% from 1: the false-alarm
        rate of a 25-seed check of two identical algorithms.
        """
        a, b = np.array(self._ok(self.ours)), np.array(self._ok(self.scipy))
        mw = stats.mannwhitneyu(a, b, alternative="two-sided")
        ks = stats.ks_2samp(a, b)
        reached = [[len(a), len(self.ours) - len(a)], [len(b), len(self.scipy) - len(b)]]
        pooled = np.array([np.nan if v is None else v for v in self.ours + self.scipy], dtype=float)
        rng = np.random.default_rng(seed)
        ratios = np.nanmedian(rng.choice(pooled, (rounds, subsample)), axis=1) / np.nanmedian(
            rng.choice(pooled, (rounds, subsample)), axis=1
        )
        return {
            "runs": len(self.ours),
            "ours_median": float(np.median(a)),
            "scipy_median": float(np.median(b)),
            "ours_mean": float(np.mean(a)),
            "scipy_mean": float(np.mean(b)),
            "ratio": float(np.median(a) / np.median(b)),
            "mannwhitney_p": float(mw.pvalue),
            "ks_p": float(ks.pvalue),
            "ours_reached": len(a),
            "scipy_reached": len(b),
            "reached_fisher_p": float(stats.fisher_exact(reached).pvalue),
            f"same_distribution_{subsample}_seed_ratio_outside_15pct": float(np.mean(np.abs(ratios - 1.0) > 0.15)),
            f"same_distribution_{subsample}_seed_ratio_90pct": [float(v) for v in np.percentile(ratios, [5, 95])],
        }


def compare(seeds: int, *, first_seed: int = 0, show: Callable[[str], None] = lambda s: None) -> dict[str, Comparison]:
    sphere_cmp = Comparison("sphere", f"evaluations to reach {SPHERE_TARGET:g} (runs that reached it)", [], [])
    rastrigin_cmp = Comparison("rastrigin", f"best value after {RASTRIGIN_BUDGET} evaluations", [], [])
    total = 4 * seeds
    done = 0
    for seed in range(first_seed, first_seed + seeds):
        for name in ("ours", "scipy"):
            c = Counted(sphere, target=SPHERE_TARGET, budget=SPHERE_BUDGET)
            if name == "ours":
                run_ours(c, seed, SPHERE_BUDGET)
            else:
                run_scipy(c, seed, SPHERE_BUDGET // 10)
            getattr(sphere_cmp, name).append(None if c.reached is None else float(c.reached))
            done += 1
            what = f"{c.reached} evaluations" if c.reached else f"stagnated at {c.best:.2e} after {c.count} evaluations"
            show(f"[{done}/{total}] sphere    seed {seed:4d} {name:5s}: {what}")
        for name in ("ours", "scipy"):
            c = Counted(rastrigin, budget=RASTRIGIN_BUDGET)
            if name == "ours":
                run_ours(c, seed, RASTRIGIN_BUDGET)
            else:
                run_scipy(c, seed, RASTRIGIN_BUDGET // 10)
            getattr(rastrigin_cmp, name).append(float(c.best_at_budget))
            done += 1
            show(
                f"[{done}/{total}] rastrigin seed {seed:4d} {name:5s}: best {c.best_at_budget:.3f} after {min(c.count, RASTRIGIN_BUDGET)} evaluations"
            )
    return {"sphere": sphere_cmp, "rastrigin": rastrigin_cmp}


def plot(results: dict[str, Comparison], path: Path) -> None:
    """ECDFs of both implementations' values (and a histogram of Rastrigin's near-integer bunching)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sphere_cmp, rastrigin_cmp = results["sphere"], results["rastrigin"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    colours = {"ours": "tab:blue", "scipy": "tab:orange"}
    for ax, c, xlabel in (
        (axes[0], sphere_cmp, f"evaluations to reach {SPHERE_TARGET:g} (sphere, D 10)"),
        (axes[1], rastrigin_cmp, f"best value after {RASTRIGIN_BUDGET} evaluations (Rastrigin, D 10)"),
    ):
        t = c.distribution_tests()
        for name in ("ours", "scipy"):
            values = np.sort(np.array(c._ok(getattr(c, name))))
            # a run that never reached the target counts as +inf: the curve ends below 1
            ax.step(
                values,
                np.arange(1, len(values) + 1) / len(getattr(c, name)),
                where="post",
                color=colours[name],
                label=f"{name} ({len(values)}/{len(getattr(c, name))} runs)",
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel("fraction of runs")
        ax.set_title(f"Mann-Whitney p = {t['mannwhitney_p']:.2f}, KS p = {t['ks_p']:.2f}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
    bins = np.arange(0, max(max(rastrigin_cmp.ours), max(rastrigin_cmp.scipy)) + 0.5, 0.25)  # type: ignore[type-var]
    for name in ("ours", "scipy"):
        axes[2].hist(getattr(rastrigin_cmp, name), bins=bins, alpha=0.55, color=colours[name], label=name)
    axes[2].set_xlabel("Rastrigin best value (bins of 0.25)")
    axes[2].set_ylabel("runs")
    axes[2].set_title("best values bunch just above whole numbers", fontsize=10)
    axes[2].legend()
    fig.suptitle(
        f"babi DE/rand/1/bin vs scipy rand1bin, NP 10, F 0.5, CR 0.5, deferred, {len(sphere_cmp.ours)} seeds each",
        fontsize=11,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _print_tests(name: str, c: Comparison) -> None:
    t = c.distribution_tests()
    line = (
        f"{name:9s} {t['runs']} seeds each: ours median {t['ours_median']:.4g} mean {t['ours_mean']:.4g}, "
        f"scipy median {t['scipy_median']:.4g} mean {t['scipy_mean']:.4g}, ratio {t['ratio']:.3f}; "
        f"Mann-Whitney U p = {t['mannwhitney_p']:.3f}, KS p = {t['ks_p']:.3f}"
    )
    if name == "sphere":
        line += f"; reached {t['ours_reached']} vs {t['scipy_reached']}, Fisher p = {t['reached_fisher_p']:.3f}"
    print(line)
    lo, hi = t["same_distribution_25_seed_ratio_90pct"]  # type: ignore[misc]
    print(
        f"{'':9s} two 25-seed samples of the pooled values (one distribution): ratio outside 15% in "
        f"{100 * t['same_distribution_25_seed_ratio_outside_15pct']:.0f}% of draws, 90% of ratios in {lo:.2f}..{hi:.2f}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=25)
    parser.add_argument(
        "--compare-seeds",
        type=int,
        default=0,
        metavar="N",
        help=f"also compare the distributions over N more seeds of each (seeds {COMPARE_FIRST_SEED}..)",
    )
    parser.add_argument(
        "--png", type=Path, default=DEFAULT_PNG, help="where --compare-seeds draws (default: %(default)s)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.compare_seeds < 0:
        parser.error("--seeds must be >= 1 and --compare-seeds >= 0")

    def show(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    results = compare(args.seeds, show=show)
    big: dict[str, Comparison] | None = None
    if args.compare_seeds:
        show(f"distribution comparison: {args.compare_seeds} seeds each from seed {COMPARE_FIRST_SEED}")
        big = compare(args.compare_seeds, first_seed=COMPARE_FIRST_SEED, show=show)
        plot(big, args.png)
        show(f"wrote {args.png}")
    if args.json:
        out: dict[str, object] = {name: c.as_dict() for name, c in results.items()}
        if big is not None:
            out["distribution"] = {
                name: {**c.distribution_tests(), "ours": c.ours, "scipy": c.scipy} for name, c in big.items()
            }
        print(json.dumps(out, indent=2))
    else:
        print(f"{args.seeds} seeds (0..{args.seeds - 1}):")
        for name, c in results.items():
            d = c.summary()
            flag = "within 15%" if d["within_15pct"] else "OUTSIDE 15%"
            lo, hi = d["ratio_90ci"]  # type: ignore[misc]
            print(
                f"{name:9s} {c.measure}: ours median {c.ours_median:.4g} ({d['ours_reached']}/{d['runs']} runs), "
                f"scipy median {c.scipy_median:.4g} ({d['scipy_reached']}/{d['runs']} runs), "
                f"ratio {c.ratio:.3f} [{flag}], 90% bootstrap interval {lo:.2f}..{hi:.2f}"
            )
        if big is not None:
            print(f"distributions, {args.compare_seeds} seeds each ({COMPARE_FIRST_SEED}..), figure {args.png}:")
            for name, c in big.items():
                _print_tests(name, c)
    return 0


if __name__ == "__main__":
    sys.exit(main())
