"""Thesis 6.4 again, with simulated users: "selecting all" against IEC + non-IEC fusion.

Both methods run on the real `babi.design.DesignSession` (DE/rand/1/bin, NP 10, F 0.5, CR 0.5);
only the person is simulated. The user model (also in docs/design.md):

- Target: each user has a hidden target design per emotion: babi's shipped design for that
  emotion plus a personal offset (Gaussian, sd `TARGET_SD` per gene, clipped to 0..10), so
  users want different things (thesis 6.4: "different users expect different expressions").
- What the user cares about: a weighted distance to the target over the rounded genes that
  are shown; face genes weigh 1, body-motion genes `MOTION_WEIGHT` (thesis 6.4: examinees paid
  little attention to the body motion).
- Judgement: the user perceives that distance with multiplicative noise, d * (1 + e),
  e ~ N(0, noise) drawn afresh for every look; each user's noise is drawn from
  U(`NOISE_LOW`, `NOISE_HIGH`). Perceived scores are 10 * (1 - d_perceived / `SCORE_SPAN`),
  clipped to 0..10.
- Satisfied: as soon as a candidate on screen (a parent, or a new child) is truly within
  `SATISFIED` of the target, the user stops. Runs that never get there stop at
  `MAX_GENERATIONS` and are counted as unsatisfied.
- Actions: a button press ([Evolving], [Selection], [Reset]) is one action, a pick in a pair
  is one, adding a candidate to the case base with a score is two (choose it, enter the score).
- Patience (both methods): after `STALL_GENERATIONS` generations in which no new child looked
  better than the best seen so far, the user presses [Reset] (the case base stays).

Selecting all: every generation the user presses Evolving, picks in all 10 pairs (the one
perceived closer), presses Selection; no case base. Fusion: the user presses Evolving, picks
only in pairs where one side is clearly better (perceived distances differ by more than
`CLEAR_MARGIN` relative), adds the perceived best child to the case base with its perceived
score when that score beats the best case so far (by more than `ADD_MARGIN`), and presses
Selection; the case base estimate (eq. 1)
decides the pairs the user left. Same users, same targets, same initial populations for both.

    python benchmarks/iec_study.py [--users 30] [--json] [--de-seeds 25]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from babi.design.cases import CaseBase
from babi.design.genes import DIMENSIONS
from babi.design.session import DesignSession
from babi.design.store import DesignStore

EMOTIONS = ("pleasure", "sadness", "anger")
TARGET_SD = 2.0
MOTION_WEIGHT = 0.5
NOISE_LOW, NOISE_HIGH = 0.05, 0.25
SCORE_SPAN = 12.0
SATISFIED = 3.0
MAX_GENERATIONS = 150
CLEAR_MARGIN = 0.25
ADD_MARGIN = 0.0
STALL_GENERATIONS = 10
TUNABLE = (
    "TARGET_SD",
    "MOTION_WEIGHT",
    "NOISE_LOW",
    "NOISE_HIGH",
    "SATISFIED",
    "MAX_GENERATIONS",
    "CLEAR_MARGIN",
    "ADD_MARGIN",
    "STALL_GENERATIONS",
)

REPO = Path(__file__).resolve().parent.parent
PNG = REPO / "docs" / "img" / "iec_study.png"


@dataclass
class SimUser:
    user: int
    targets: dict[str, np.ndarray]
    noise: float
    rng: np.random.Generator

    def distance(self, genes: tuple[int, ...], emotion: str) -> float:
        weights = np.array([1.0] * 6 + [MOTION_WEIGHT] * 4)
        diff = (np.asarray(genes, dtype=float) - self.targets[emotion]) * weights
        return float(np.sqrt(np.dot(diff, diff)))

    def perceived(self, genes: tuple[int, ...], emotion: str) -> float:
        return self.distance(genes, emotion) * max(0.0, 1.0 + self.rng.normal(0.0, self.noise))

    def score_of(self, perceived: float) -> float:
        return float(np.clip(10.0 * (1.0 - perceived / SCORE_SPAN), 0.0, 10.0))


@dataclass
class Run:
    user: int
    emotion: str
    method: str
    actions: int
    generations: int
    satisfied: bool
    final_distance: float
    cases: int
    found: tuple[int, ...] = ()


@dataclass
class Stall:
    """The user's patience: after `STALL_GENERATIONS` generations whose best new child looked
    no better than the best seen so far, the user presses [Reset] (allowed in both methods)."""

    best_seen: float = np.inf
    since: int = 0

    def stuck(self, seen: float) -> bool:
        if seen < self.best_seen:
            self.best_seen, self.since = seen, 0
            return False
        self.since += 1
        if self.since >= STALL_GENERATIONS:
            self.since = 0
            self.best_seen = np.inf
            return True
        return False


def make_users(count: int, seed: int) -> list[SimUser]:
    root = np.random.default_rng(seed)
    shipped = {e: np.asarray(DesignStore(include_defaults=True).load(e).genes.values, dtype=float) for e in EMOTIONS}
    users = []
    for u in range(count):
        targets = {e: np.clip(shipped[e] + root.normal(0, TARGET_SD, DIMENSIONS), 0, 10) for e in EMOTIONS}
        users.append(
            SimUser(u, targets, float(root.uniform(NOISE_LOW, NOISE_HIGH)), np.random.default_rng(root.integers(2**63)))
        )
    return users


class Closest:
    """The closest design the user has had on screen (the true distance, for the stop rule)."""

    def __init__(self) -> None:
        self.distance = np.inf
        self.genes: tuple[int, ...] = ()

    def look(self, user: SimUser, session: DesignSession, emotion: str, side: str) -> float:
        for i in range(session.size):
            genes = session.candidate((i, side)).genes.values  # type: ignore[arg-type]
            d = user.distance(genes, emotion)
            if d < self.distance:
                self.distance, self.genes = d, genes
        return self.distance


def run_selecting_all(user: SimUser, emotion: str, session_seed: int) -> Run:
    session = DesignSession(seed=session_seed)
    stall = Stall()
    actions = 0
    closest = Closest()
    best = closest.look(user, session, emotion, "parent")
    generation = 0
    while best > SATISFIED and generation < MAX_GENERATIONS:
        session.evolve()
        actions += 1
        best = closest.look(user, session, emotion, "child")
        if best <= SATISFIED:
            break
        picks = {}
        seen = np.inf
        for i, (parent, child) in enumerate(session.pairs()):
            assert child is not None
            dp = user.perceived(parent.genes.values, emotion)
            dc = user.perceived(child.genes.values, emotion)
            picks[i] = "child" if dc <= dp else "parent"
            actions += 1
            seen = min(seen, dc)
        session.select(picks)
        actions += 1
        generation += 1
        best = closest.look(user, session, emotion, "parent")
        if stall.stuck(seen):
            session.reset()
            actions += 1
    return Run(user.user, emotion, "selecting_all", actions, generation, best <= SATISFIED, best, 0, closest.genes)


def run_fusion(user: SimUser, emotion: str, session_seed: int) -> Run:
    session = DesignSession(seed=session_seed, cases=CaseBase(DIMENSIONS))
    stall = Stall()
    actions = 0
    closest = Closest()
    best = closest.look(user, session, emotion, "parent")
    best_case_score = -np.inf
    generation = 0
    while best > SATISFIED and generation < MAX_GENERATIONS:
        session.evolve()
        actions += 1
        best = closest.look(user, session, emotion, "child")
        if best <= SATISFIED:
            break
        picks = {}
        top: tuple[float, int] | None = None
        for i, (parent, child) in enumerate(session.pairs()):
            assert child is not None
            dp = user.perceived(parent.genes.values, emotion)
            dc = user.perceived(child.genes.values, emotion)
            if abs(dp - dc) > CLEAR_MARGIN * max(dp, dc):
                picks[i] = "child" if dc < dp else "parent"
                actions += 1
            if top is None or dc < top[0]:
                top = (dc, i)
        if top is not None:
            score = user.score_of(top[0])
            if score > best_case_score + ADD_MARGIN:
                session.add_case((top[1], "child"), score)
                best_case_score = score
                actions += 2
        session.select(picks)
        actions += 1
        generation += 1
        best = closest.look(user, session, emotion, "parent")
        if stall.stuck(top[0] if top is not None else np.inf):
            session.reset()
            actions += 1
    return Run(
        user.user, emotion, "fusion", actions, generation, best <= SATISFIED, best, len(session.cases), closest.genes
    )


def study(users: int, seed: int, *, show: Callable[[str], None]) -> list[Run]:
    runs: list[Run] = []
    population = make_users(users, seed)
    total = len(population) * len(EMOTIONS)
    done = 0
    started = time.monotonic()
    for user in population:
        for k, emotion in enumerate(EMOTIONS):
            session_seed = seed * 100_000 + user.user * 10 + k
            # each run gets its own perception noise stream, so changing one method's model
            # leaves the other's runs exactly as they were
            user.rng = np.random.default_rng([seed, user.user, k, 0])
            a = run_selecting_all(user, emotion, session_seed)
            user.rng = np.random.default_rng([seed, user.user, k, 1])
            b = run_fusion(user, emotion, session_seed)
            runs += [a, b]
            done += 1
            show(
                f"[{done}/{total}] user {user.user:2d} {emotion:8s}: selecting all {a.actions:4d} actions "
                f"({a.generations} gen), fusion {b.actions:4d} actions ({b.generations} gen, {b.cases} cases) "
                f"[{time.monotonic() - started:.0f} s]"
            )
    return runs


def summarize(runs: list[Run]) -> dict[str, object]:
    def per_user(method: str, field: str) -> np.ndarray:
        users = sorted({r.user for r in runs})
        return np.array(
            [np.mean([getattr(r, field) for r in runs if r.user == u and r.method == method]) for u in users]
        )

    sa, fu = per_user("selecting_all", "actions"), per_user("fusion", "actions")
    sa_g, fu_g = per_user("selecting_all", "generations"), per_user("fusion", "generations")
    test = stats.ttest_rel(sa, fu)
    by_emotion = {
        e: {
            m: float(np.mean([r.actions for r in runs if r.emotion == e and r.method == m]))
            for m in ("selecting_all", "fusion")
        }
        for e in EMOTIONS
    }
    return {
        "users": len(sa),
        "emotions": list(EMOTIONS),
        "selecting_all_actions": float(sa.mean()),
        "fusion_actions": float(fu.mean()),
        "ratio": float(sa.mean() / fu.mean()),
        "selecting_all_generations": float(sa_g.mean()),
        "fusion_generations": float(fu_g.mean()),
        "t": float(test.statistic),
        "df": int(len(sa) - 1),
        "p_value": float(test.pvalue),
        "unsatisfied": {
            m: sum(1 for r in runs if r.method == m and not r.satisfied) for m in ("selecting_all", "fusion")
        },
        "by_emotion_actions": by_emotion,
        "fusion_mean_cases": float(np.mean([r.cases for r in runs if r.method == "fusion"])),
        "model": {
            "target_sd": TARGET_SD,
            "motion_weight": MOTION_WEIGHT,
            "noise": [NOISE_LOW, NOISE_HIGH],
            "satisfied_within": SATISFIED,
            "max_generations": MAX_GENERATIONS,
            "clear_margin": CLEAR_MARGIN,
            "add_margin": ADD_MARGIN,
            "stall_generations": STALL_GENERATIONS,
        },
    }


def draw(runs: list[Run], summary: dict[str, object], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    users = sorted({r.user for r in runs})
    sa = [np.mean([r.actions for r in runs if r.user == u and r.method == "selecting_all"]) for u in users]
    fu = [np.mean([r.actions for r in runs if r.user == u and r.method == "fusion"]) for u in users]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [1, 1.4]})
    for a, b in zip(sa, fu, strict=True):
        left.plot([0, 1], [a, b], color="#999999", lw=0.8, alpha=0.7)
    left.scatter([0] * len(sa), sa, color="#c0392b", zorder=3, label="selecting all")
    left.scatter([1] * len(fu), fu, color="#2471a3", zorder=3, label="fusion")
    left.set_xticks([0, 1], ["selecting all", "fusion"])
    left.set_xlim(-0.4, 1.4)
    left.set_ylabel("user actions until satisfied (mean of 3 emotions)")
    left.set_title(
        f"per user (n={len(users)}): {summary['selecting_all_actions']:.0f} vs {summary['fusion_actions']:.0f}, "
        f"ratio {summary['ratio']:.2f}\npaired t({summary['df']}) = {summary['t']:.2f}, p = {summary['p_value']:.1e}",
        fontsize=10,
    )
    data, labels, colors = [], [], []
    for e in EMOTIONS:
        for m, c in (("selecting_all", "#c0392b"), ("fusion", "#2471a3")):
            data.append([r.actions for r in runs if r.emotion == e and r.method == m])
            labels.append(f"{e}\n{'all' if m == 'selecting_all' else 'fusion'}")
            colors.append(c)
    box = right.boxplot(data, patch_artist=True, widths=0.6)
    for patch, c in zip(box["boxes"], colors, strict=True):
        patch.set_facecolor(c)
        patch.set_alpha(0.45)
    right.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    right.set_ylabel("user actions per design")
    right.set_title("distribution per emotion and method (simulated users)", fontsize=10)
    fig.suptitle("IEC study (thesis 6.4) replicated with simulated users on babi.design", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_designs(runs: list[Run], user: SimUser, path: Path, *, show: Callable[[str], None]) -> bool:
    """Like thesis Figs. 66-68: per emotion, user 0's hidden target and what each method found.

    Faces are babi's own SVGs rasterized with `rsvg-convert` (librsvg2-bin); without it, skip.
    """
    import shutil
    import subprocess
    import tempfile

    if shutil.which("rsvg-convert") is None:
        show("rsvg-convert not found (apt-get install librsvg2-bin): skipping the face figure")
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from babi.design.face import face_svg

    columns = [("target (hidden)", None), ("selecting all", "selecting_all"), ("fusion", "fusion")]
    fig, axes = plt.subplots(len(EMOTIONS), len(columns), figsize=(7.5, 2.7 * len(EMOTIONS)))
    with tempfile.TemporaryDirectory() as tmp:
        for row, emotion in enumerate(EMOTIONS):
            for col, (title, method) in enumerate(columns):
                if method is None:
                    genes = tuple(round(v) for v in user.targets[emotion])
                    label = f"{emotion}: {title}"
                else:
                    run = next(r for r in runs if r.user == user.user and r.emotion == emotion and r.method == method)
                    genes = run.found
                    label = f"{title}: {run.actions} actions"
                svg, png = Path(tmp) / "f.svg", Path(tmp) / "f.png"
                svg.write_text(face_svg(list(genes)))
                subprocess.run(["rsvg-convert", str(svg), "-o", str(png)], check=True)
                ax = axes[row][col]
                ax.imshow(mpimg.imread(png))
                ax.set_axis_off()
                ax.set_title(f"{label}\n{{{','.join(map(str, genes[6:]))}}}", fontsize=8)
    fig.suptitle("simulated user 0: target and found designs (p7..p10 in braces)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def draw_motion(genes: tuple[int, ...], path: Path, *, frames: int = 6) -> None:
    """Like thesis Fig. 69: the body wireframe at moments of a found design's motion."""
    import subprocess
    import tempfile

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from babi.design.genes import Genes, motion_from_genes
    from babi.design.wireframe import pose_frames, wireframe_svg

    motion = motion_from_genes(Genes(tuple(genes)), "anger")
    poses = pose_frames(motion.timeline(), fps=50)
    picks = [poses[round(k * (len(poses) - 1) / (frames - 1))] for k in range(frames)]
    fig, axes = plt.subplots(1, frames, figsize=(2.2 * frames, 2.6))
    with tempfile.TemporaryDirectory() as tmp:
        for ax, (t_ms, lower, upper) in zip(axes, picks, strict=True):
            svg, png = Path(tmp) / "w.svg", Path(tmp) / "w.png"
            svg.write_text(wireframe_svg(lower, upper, yaw=-55, pitch=15))
            subprocess.run(["rsvg-convert", str(svg), "-o", str(png)], check=True)
            ax.imshow(mpimg.imread(png))
            ax.set_axis_off()
            ax.set_title(f"t = {t_ms / 1000:.2f} s", fontsize=8)
    fig.suptitle(
        f"motion of the found anger design, p7..p10 = {{{','.join(map(str, genes[6:]))}}} (wireframe, 32 lines, 122 vertices)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--users", type=int, default=30)
    parser.add_argument("--seed", type=int, default=2021)
    parser.add_argument("--de-seeds", type=int, default=25, help="seeds for the DE-vs-scipy sanity part (0 skips it)")
    parser.add_argument("--png", type=Path, default=PNG)
    parser.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="change a user-model constant for a sensitivity run, e.g. --set STALL_GENERATIONS=1000",
    )
    args = parser.parse_args(argv)
    show = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    for item in args.set:
        name, _, value = item.partition("=")
        if name not in TUNABLE:
            parser.error(f"--set {item}: not a model constant (choose from {', '.join(TUNABLE)})")
        globals()[name] = type(globals()[name])(value)

    runs = study(args.users, args.seed, show=show)
    summary = summarize(runs)
    if args.de_seeds > 0:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import de_sanity

        show(f"DE sanity against scipy, {args.de_seeds} seeds ...")
        sanity = de_sanity.compare(args.de_seeds, show=show)
        summary["de_vs_scipy"] = {name: c.ratio for name, c in sanity.items()}
        summary["de_vs_scipy_detail"] = {name: c.summary() for name, c in sanity.items()}
    draw(runs, summary, args.png)
    summary["png"] = str(args.png)
    designs_png = args.png.with_name("face_iec_designs.png")
    if draw_designs(runs, make_users(1, args.seed)[0], designs_png, show=show):
        summary["designs_png"] = str(designs_png)
        motion_png = args.png.with_name("wireframe_iec_anger_motion.png")
        found = next(r for r in runs if r.user == 0 and r.emotion == "anger" and r.method == "fusion").found
        draw_motion(found, motion_png)
        summary["motion_png"] = str(motion_png)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"selecting all: {summary['selecting_all_actions']:.1f} actions, {summary['selecting_all_generations']:.1f} generations\n"
            f"fusion:        {summary['fusion_actions']:.1f} actions, {summary['fusion_generations']:.1f} generations\n"
            f"ratio {summary['ratio']:.2f} (thesis: 264 s / 90 s = 2.9), paired t({summary['df']}) = {summary['t']:.2f}, "
            f"p = {summary['p_value']:.2e}; unsatisfied runs {summary['unsatisfied']}"
        )
        if "de_vs_scipy" in summary:
            print(f"DE vs scipy (ours / scipy): {summary['de_vs_scipy']}")
        print(f"figure: {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
