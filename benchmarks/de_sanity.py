"""Is babi's DE/rand/1/bin scipy's? The same distribution of results over 200 seeds.

The claim: `babi.design.de.minimize` with `DEConfig(population=10, f=0.5, cr=0.5)` is the
algorithm of ``scipy.optimize.differential_evolution(func, bounds, strategy="rand1bin",
popsize=1, mutation=0.5, recombination=0.5, updating="deferred", init="random",
polish=False, tol=0, atol=0)`` at D 10 (popsize 1 x D 10 = NP 10): all children of a
generation from the same parents (`updating="deferred"`; scipy's default, "immediate",
is another algorithm), uniform initialization, greedy pairwise selection.

The criterion is the distribution of results over `--seeds` seeds (200; seeds 1000..1199)
of each implementation, evaluations counted by the same wrapper for both, initial population
included:

- sphere (D 10, bounds +-5.12): evaluations until one reaches 1e-3 (a run that stagnates
  before 50,000 counts as never, +inf; with NP 10 at D 10 both stagnate often);
- Rastrigin (D 10, bounds +-5.12): best value after 20,000 evaluations.

Passed when no test finds a difference at `--alpha` (0.05): two-sided Mann-Whitney U and
two-sample Kolmogorov-Smirnov on both measures, Fisher's exact test on how many sphere runs
reached the target. To show the criterion can fail, the same seeds also run a DE that is not
scipy's (ours with CR 0.9, `VARIANT`), which must be told apart. A 25-seed ratio of medians
is not a criterion: from one distribution it lands outside 15 % in about a third of draws
on Rastrigin (the figure is printed).

    python benchmarks/de_sanity.py [--seeds 200] [--first-seed 1000] [--alpha 0.05] [--png PATH] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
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
FIRST_SEED = 1000
OURS = DEConfig(population=10, f=0.5, cr=0.5)
VARIANT = DEConfig(population=10, f=0.5, cr=0.9)
SCIPY_SETTINGS = {
    "strategy": "rand1bin",
    "popsize": 1,
    "mutation": 0.5,
    "recombination": 0.5,
    "updating": "deferred",
    "init": "random",
    "polish": False,
    "tol": 0,
    "atol": 0,
}
DEFAULT_PNG = Path(__file__).resolve().parent.parent / "docs" / "img" / "de_vs_scipy.png"


def sphere(x: np.ndarray) -> float:
    return float(np.dot(x, x))


def rastrigin(x: np.ndarray) -> float:
    return float(10.0 * len(x) + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x)))


class Counted:
    """Counts evaluations and remembers the best value within the budget and when a target was reached."""

    def __init__(self, func: Callable[[np.ndarray], float], *, target: float | None = None, budget: int) -> None:
        self.func = func
        self.target = target
        self.budget = budget
        self.count = 0
        self.best_at_budget = np.inf
        self.reached: int | None = None

    def __call__(self, x: np.ndarray) -> float:
        value = self.func(np.asarray(x, dtype=float))
        self.count += 1
        if self.count <= self.budget:
            self.best_at_budget = min(self.best_at_budget, value)
        if self.reached is None and self.target is not None and value <= self.target:
            self.reached = self.count
        return value


def run_scipy(counted: Counted, seed: int) -> None:
    def done(*_args: object, **_kwargs: object) -> bool:
        return counted.reached is not None or counted.count >= counted.budget

    differential_evolution(
        counted,
        BOUNDS,
        maxiter=counted.budget // 10,
        rng=np.random.default_rng(seed),
        callback=done,
        **SCIPY_SETTINGS,  # type: ignore[arg-type]
    )


def run_ours(counted: Counted, seed: int, config: DEConfig = OURS) -> None:
    minimize(
        counted,
        Bounds.of(BOUNDS),
        config=config,
        seed=seed,
        max_evaluations=counted.budget,
        target=counted.target,
        tol=0.0,
        atol=0.0,
    )


Runner = Callable[[Counted, int], None]
RUNNERS: dict[str, Runner] = {
    "ours": run_ours,
    "scipy": run_scipy,
    "variant": lambda counted, seed: run_ours(counted, seed, VARIANT),
}


@dataclass
class Samples:
    """Per seed: evaluations to the sphere target (inf: never) and the Rastrigin best value."""

    sphere: list[float]
    rastrigin: list[float]


def sample(name: str, seeds: range, *, show: Callable[[str], None] = lambda s: None) -> Samples:
    run = RUNNERS[name]
    out = Samples([], [])
    started = time.monotonic()
    for k, seed in enumerate(seeds):
        c = Counted(sphere, target=SPHERE_TARGET, budget=SPHERE_BUDGET)
        run(c, seed)
        out.sphere.append(float(c.reached) if c.reached is not None else np.inf)
        c = Counted(rastrigin, budget=RASTRIGIN_BUDGET)
        run(c, seed)
        out.rastrigin.append(float(c.best_at_budget))
        if (k + 1) % 20 == 0 or k + 1 == len(seeds):
            show(f"{name:8s} {k + 1}/{len(seeds)} seeds [{time.monotonic() - started:.0f} s]")
    return out


@dataclass
class Verdict:
    measure: str
    mannwhitney_p: float
    ks_p: float
    fisher_p: float | None
    a_median: float
    b_median: float
    a_reached: int
    b_reached: int
    runs: int
    passed: bool


def same_distribution(measure: str, a: list[float], b: list[float], *, alpha: float = 0.05) -> Verdict:
    """No difference found at `alpha` by Mann-Whitney U, KS and (if some runs never reached the
    target, +inf) Fisher's exact test on the reach counts."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    mw = float(stats.mannwhitneyu(x, y, alternative="two-sided").pvalue)
    ks = float(stats.ks_2samp(x, y).pvalue)
    reached = [int(np.isfinite(x).sum()), int(np.isfinite(y).sum())]
    fisher = None
    if reached != [len(x), len(y)]:
        fisher = float(
            stats.fisher_exact([[reached[0], len(x) - reached[0]], [reached[1], len(y) - reached[1]]]).pvalue
        )
    ps = [mw, ks] + ([fisher] if fisher is not None else [])
    return Verdict(
        measure,
        mw,
        ks,
        fisher,
        float(np.median(x)),
        float(np.median(y)),
        reached[0],
        reached[1],
        len(x),
        all(p >= alpha for p in ps),
    )


def median_ratio_false_alarms(a: list[float], b: list[float], *, subsample: int = 25, rounds: int = 4000) -> float:
    """How often two `subsample`-seed samples of the pooled runs (one distribution) give a ratio
    of medians more than 15 % from 1: why a 25-seed median ratio is no criterion."""
    pooled = np.asarray(a + b, dtype=float)
    pooled = pooled[np.isfinite(pooled)]
    rng = np.random.default_rng(0)
    ratios = np.median(rng.choice(pooled, (rounds, subsample)), axis=1) / np.median(
        rng.choice(pooled, (rounds, subsample)), axis=1
    )
    return float(np.mean(np.abs(ratios - 1.0) > 0.15))


def plot(samples: dict[str, Samples], path: Path, verdicts: dict[str, Verdict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    colours = {"ours": "tab:blue", "scipy": "tab:orange", "variant": "tab:gray"}
    labels = {"ours": "babi", "scipy": "scipy (deferred)", "variant": "babi with CR 0.9 (not scipy's)"}
    for ax, measure, xlabel in (
        (axes[0], "sphere", f"evaluations to reach {SPHERE_TARGET:g} (sphere, D 10)"),
        (axes[1], "rastrigin", f"best value after {RASTRIGIN_BUDGET} evaluations (Rastrigin, D 10)"),
    ):
        for name, s in samples.items():
            values = np.sort(np.asarray(getattr(s, measure)))
            finite = values[np.isfinite(values)]
            ax.step(
                finite,
                np.arange(1, len(finite) + 1) / len(values),
                where="post",
                color=colours[name],
                ls=":" if name == "variant" else "-",
                label=f"{labels[name]} ({len(finite)}/{len(values)})" if measure == "sphere" else labels[name],
            )
        v = verdicts[measure]
        ax.set_title(f"babi vs scipy: Mann-Whitney p = {v.mannwhitney_p:.2f}, KS p = {v.ks_p:.2f}", fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("fraction of runs")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    runs = len(samples["ours"].sphere)
    fig.suptitle(
        f"DE/rand/1/bin, NP 10, F 0.5, CR 0.5, updating='deferred': babi vs scipy, {runs} seeds each", fontsize=11
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _json_safe(value: object) -> object:
    """+inf (a run that never reached the target, or a median of such runs) as null."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=200)
    parser.add_argument("--first-seed", type=int, default=FIRST_SEED)
    parser.add_argument("--alpha", type=float, default=0.05)
    parser.add_argument("--png", type=Path, default=DEFAULT_PNG)
    parser.add_argument("--no-png", action="store_true")
    parser.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    args = parser.parse_args(argv)
    if args.seeds < 20 or not 0 < args.alpha < 1:
        parser.error("--seeds must be >= 20 and --alpha in (0, 1)")

    def show(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    started = time.monotonic()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    samples = {name: sample(name, seeds, show=show) for name in RUNNERS}
    verdicts = {
        m: same_distribution(m, getattr(samples["ours"], m), getattr(samples["scipy"], m), alpha=args.alpha)
        for m in ("sphere", "rastrigin")
    }
    variant = {
        m: same_distribution(m, getattr(samples["variant"], m), getattr(samples["scipy"], m), alpha=args.alpha)
        for m in ("sphere", "rastrigin")
    }
    passed = all(v.passed for v in verdicts.values())
    told_apart = not all(v.passed for v in variant.values())
    false_alarms = {
        m: median_ratio_false_alarms(getattr(samples["ours"], m), getattr(samples["scipy"], m))
        for m in ("sphere", "rastrigin")
    }
    out = {
        "claim": "babi.design.de.minimize(DEConfig(10, 0.5, 0.5)) draws from the distribution of "
        "scipy.optimize.differential_evolution(" + ", ".join(f"{k}={v!r}" for k, v in SCIPY_SETTINGS.items()) + ")",
        "seeds": [seeds.start, seeds.stop - 1],
        "alpha": args.alpha,
        "passed": passed,
        "verdicts": {m: asdict(v) for m, v in verdicts.items()},
        "variant": {"config": asdict(VARIANT), "told_apart": told_apart, **{m: asdict(v) for m, v in variant.items()}},
        "median_ratio_25_seeds_outside_15pct": false_alarms,
        "samples": {name: asdict(s) for name, s in samples.items()},
        "wall_s": round(time.monotonic() - started, 1),
    }
    if not args.no_png:
        plot(samples, args.png, verdicts)
        out["png"] = str(args.png)
    if args.json:
        print(json.dumps(_json_safe(out), indent=2, allow_nan=False))
        return 0
    print(out["claim"])
    print(f"{args.seeds} seeds each ({seeds.start}..{seeds.stop - 1}), alpha {args.alpha}:")
    for label, table in (("babi vs scipy", verdicts), ("CR 0.9 vs scipy", variant)):
        for m, v in table.items():
            fisher = (
                "" if v.fisher_p is None else f", reached {v.a_reached} vs {v.b_reached} (Fisher p = {v.fisher_p:.3f})"
            )
            print(
                f"  {label:16s} {m:9s} median {v.a_median:.4g} vs {v.b_median:.4g}; "
                f"Mann-Whitney p = {v.mannwhitney_p:.3f}, KS p = {v.ks_p:.3f}{fisher} -> "
                f"{'no difference' if v.passed else 'DIFFERENT'}"
            )
    print(
        f"criterion: {'PASSED' if passed else 'FAILED'} (babi is scipy's); the variant is {'told apart' if told_apart else 'NOT told apart'}"
    )
    print(
        "25-seed ratio of medians outside 15 % from one distribution: "
        + ", ".join(f"{m} {100 * p:.0f} % of draws" for m, p in false_alarms.items())
    )
    print(f"wall {out['wall_s']} s" + (f", figure {args.png}" if not args.no_png else ""))
    return 0 if passed and told_apart else 1


if __name__ == "__main__":
    sys.exit(main())
