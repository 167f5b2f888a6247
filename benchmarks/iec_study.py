"""Thesis 6.4 again, with simulated users: "selecting all" against IEC + non-IEC fusion, in seconds.

The thesis measured the time eight people took to design an emotion: 264 s with "selecting
all" (the person picks in every pair, no case base) against 90 s with the fusion method
(paired t-test, t(7) = 7.63). Here both methods run on babi's real engine - `DesignSession`
(DE/rand/1/bin, NP 10, F 0.5, CR 0.5) and, for fusion, the Fig. 46 search `AutoSearch` - and
only the person is simulated. Their time comes from the Keystroke-Level Model (Card, Moran &
Newell 1980, CACM 23(7)): published operator times, summed over what the person does.

KLM operators (seconds): K keystroke 0.28 (average non-secretary typist), P point with the
mouse 1.10, B mouse button click 0.20, H home the hand between mouse and keyboard 0.40,
M mental preparation 1.35, R system response (as given). What each action costs:

    look      M                 one look at a pair (parent | child), or at a suggestion next
                                to the best case
    pick      P B               tick a pair's checkbox
    button    P B               [Evolving], [Selection], [Reset], [Fast-forward 10]
    add case  P B M [P B B..] P B
                                choose the candidate, decide the score, step the score editor
                                (0.5 a click) from what it shows (the candidate's score, else
                                its estimate), [Add to case base]
    confirm   P B M             open a candidate enlarged and look again before keeping it

The simulated person (per user model, `MODELS`; all constants in the JSON):

- wants a hidden target per emotion: babi's shipped design plus a personal Gaussian offset
  (sd `TARGET_SD` per gene, clipped to 0..10): different users want different things (6.4);
- cares about a weighted distance over the shown genes: face genes 1, body genes
  `MOTION_WEIGHT` (6.4: examinees paid little attention to the body motion);
- perceives that distance with noise, afresh at every look: multiplicative d (1 + e) or
  additive d + e, e ~ N(0, s) with s per user from the model's range; an inconsistent user
  also lapses (a look at random) and changes their mind (the target drifts at every look);
- scores what they see as 10 (1 - d_perceived / `SCORE_SPAN`), on the editor's 0.5 grid;
- stops on what they perceive, not on the truth: a candidate that looks within `SATISFIED`
  is opened and looked at again (confirm); if it still looks within, they keep it and stop;
- presses [Reset] when `STALL` rounds in a row brought nothing that looked better (both arms);
- gives up at `CAP_S` of their time (one hour) and keeps what looked best: a censored run.

Selecting all (thesis 6.4): [Evolving], a look at each of the 10 pairs and a pick in each (the
one that looks closer), [Selection]; no case base. Fusion (Fig. 46, the studio's operations):
[Evolving] and a look at the 10 pairs once; the best-looking candidate goes into the case base
with its score; then in rounds: [Fast-forward 10] (ten generations of the non-IEC search,
eq. 1 fitness; R = `FORWARD_R_S`), a look at the best new suggestion next to the best case
(`LOOKS`); when it looks better by `MARGIN` twice (`CHECK_TWICE`: a second look before
changing the case base), it is added with a score above the best case's; when there is no new
suggestion (the population has settled on the best case) the person presses [Reset].

Final quality is the true distance of the kept design at the stop. Censored runs are counted
per arm and enter the tests at the cap. The test is the paired Wilcoxon signed-rank test over
users (each user's mean over the three emotions), also run on quality.

Seeds: the method's parameter (`SearchConfig.apart`) and the fusion person's habits (`LOOKS`,
`MARGIN`, `CHECK_TWICE`) were chosen on users from `TUNING_SEED` (7); the figures reported in
docs/design.md are for users from `--seed` (2021), not looked at while choosing.

    python benchmarks/iec_study.py [--users 30] [--seed 2021] [--json] [--png PATH] [--models a,b]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
from scipy import stats

from babi.design.autosearch import AutoSearch, SearchConfig
from babi.design.cases import CaseBase
from babi.design.genes import DIMENSIONS
from babi.design.session import Candidate, DesignSession
from babi.design.store import DesignStore

EMOTIONS = ("pleasure", "sadness", "anger")
KLM_S = {"K": 0.28, "P": 1.10, "B": 0.20, "H": 0.40, "M": 1.35}
ACTION_OPERATORS = {"look": "M", "pick": "PB", "button": "PB", "confirm": "PBM"}
ADD_CASE_OPERATORS = "PB M [PB B...] PB"
"""Choose the candidate, decide the score, step the score editor (0.5 per click) from what it
shows, press [Add to case base]; see `UserTime.add_case`."""
ACTION_COUNTS = {"look": 0, "pick": 1, "button": 1, "confirm": 1}
"""User actions (operations with mouse or keyboard) per action; a look is not one."""

TARGET_SD = 2.0
MOTION_WEIGHT = 0.5
SCORE_SPAN = 12.0
SATISFIED = 3.0
STALL = 8
FORWARD = 10
LOOKS = 1
APART = SearchConfig().apart
SCORE_GRID = 0.5
CHECK_TWICE = 1
MARGIN = 0.1
FORWARD_R_S = 0.25
CAP_S = 3600.0
TUNING_SEED = 7
DEFAULT_SEED = 2021
TUNABLE = (
    "TARGET_SD",
    "MOTION_WEIGHT",
    "SCORE_SPAN",
    "SATISFIED",
    "STALL",
    "FORWARD",
    "LOOKS",
    "APART",
    "CHECK_TWICE",
    "MARGIN",
    "CAP_S",
)

REPO = Path(__file__).resolve().parent.parent
PNG = REPO / "docs" / "img" / "iec_study.png"


@dataclass(frozen=True)
class UserModel:
    name: str
    noise: Literal["multiplicative", "additive"]
    low: float
    high: float
    lapse: float = 0.0
    """Chance that a look is a random judgement (perceived distance uniform in 0..SCORE_SPAN)."""
    drift_sd: float = 0.0
    """Per look and gene: the target wanders (a person who changes their mind)."""
    about: str = ""


MODELS = (
    UserModel("baseline", "multiplicative", 0.05, 0.25, about="d (1 + e), s ~ U(0.05, 0.25) per user"),
    UserModel("precise", "multiplicative", 0.0, 0.05, about="d (1 + e), s ~ U(0, 0.05)"),
    UserModel("noisy", "multiplicative", 0.25, 0.45, about="d (1 + e), s ~ U(0.25, 0.45)"),
    UserModel("additive", "additive", 0.3, 1.0, about="d + e, s ~ U(0.3, 1.0) distance units"),
    UserModel(
        "inconsistent",
        "multiplicative",
        0.05,
        0.25,
        lapse=0.1,
        drift_sd=0.02,
        about="baseline noise, 10 % random looks, target drifts sd 0.02 per gene per look",
    ),
)


@dataclass
class UserTime:
    """The person's time by the KLM, and what they did."""

    seconds: float = 0.0
    actions: int = 0
    counts: dict[str, float] = field(default_factory=dict)

    def do(self, action: str, times: int = 1) -> None:
        self.spend(action, ACTION_OPERATORS[action] * times, ACTION_COUNTS[action] * times, times)

    def add_case(self, default: float, score: float) -> None:
        """Choose the candidate, decide the score, step the score editor from what it shows
        (the candidate's score or estimate) to it in 0.5 steps, press [Add to case base]."""
        steps = round(abs(score - default) / SCORE_GRID)
        editor = ("PB" + "B" * (steps - 1)) if steps else ""
        self.spend("add_case", "PBM" + editor + "PB", 2 + steps, 1)

    def spend(self, action: str, operators: str, actions: int, times: int) -> None:
        self.seconds += sum(KLM_S[op] for op in operators)
        self.actions += actions
        self.counts[action] = self.counts.get(action, 0) + times

    def wait(self, seconds: float) -> None:
        self.seconds += seconds
        self.counts["wait_s"] = self.counts.get("wait_s", 0.0) + seconds


@dataclass
class SimUser:
    user: int
    model: UserModel
    base_targets: dict[str, np.ndarray]
    noise: float
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    target: np.ndarray = field(default_factory=lambda: np.zeros(DIMENSIONS))

    def begin(self, emotion: str, rng: np.random.Generator) -> None:
        self.target = self.base_targets[emotion].copy()
        self.rng = rng

    def distance(self, genes: Sequence[int]) -> float:
        weights = np.array([1.0] * 6 + [MOTION_WEIGHT] * 4)
        diff = (np.asarray(genes, dtype=float) - self.target) * weights
        return float(np.sqrt(np.dot(diff, diff)))

    def perceive(self, genes: Sequence[int]) -> float:
        m = self.model
        if m.drift_sd > 0:
            self.target = np.clip(self.target + self.rng.normal(0.0, m.drift_sd, DIMENSIONS), 0, 10)
        if m.lapse > 0 and self.rng.random() < m.lapse:
            return float(self.rng.uniform(0.0, SCORE_SPAN))
        d = self.distance(genes)
        e = self.rng.normal(0.0, self.noise)
        return max(0.0, d * (1.0 + e) if m.noise == "multiplicative" else d + e)

    @staticmethod
    def score_of(perceived: float) -> float:
        """On the score editor's grid of 0.5."""
        raw = float(np.clip(10.0 * (1.0 - perceived / SCORE_SPAN), 0.0, 10.0))
        return round(raw / SCORE_GRID) * SCORE_GRID

    def satisfied(self, genes: Sequence[int], perceived: float, clock: UserTime) -> bool:
        """A candidate that looks good enough is opened and looked at again before keeping it."""
        if perceived > SATISFIED:
            return False
        clock.do("confirm")
        return self.perceive(genes) <= SATISFIED


@dataclass(frozen=True)
class Shown:
    """A candidate as the page shows it: its genes and what the score editor starts at."""

    genes: tuple[int, ...]
    default_score: float


class DesignUI(Protocol):
    """What the simulated person operates: the engine directly, or the studio page."""

    async def evolve(self) -> None: ...
    async def pairs(self) -> list[tuple[Shown, Shown | None]]: ...
    async def pick(self, pair: int, side: str) -> None: ...
    async def select(self) -> None: ...
    async def reset(self) -> None: ...
    async def add_case(self, pair: int, side: str, score: float) -> None: ...
    async def add_genes(self, genes: tuple[int, ...], score: float) -> None: ...
    async def fast_forward(self) -> None: ...
    async def suggestions(self) -> list[Shown]: ...
    async def progress(self) -> tuple[int, int]:
        """(generations so far, cases in the case base)."""
        ...


def default_score(score: float | None, estimate: float | None) -> float:
    """What the studio's score editor starts at (studio.js `defaultScore`): the candidate's
    score, else its estimate on the 0.5 grid (halves round up), else 5."""
    if score is not None:
        return score
    if estimate is not None:
        return math.floor(estimate / SCORE_GRID + 0.5) * SCORE_GRID
    return 5.0


class EngineUI:
    """The person's operations straight on `AutoSearch`: what the studio's API calls."""

    def __init__(self, session_seed: int, *, forward_s: list[float] | None = None) -> None:
        self.search = AutoSearch(
            DesignSession(seed=session_seed, cases=CaseBase(DIMENSIONS)),
            SearchConfig(pace_s=0.0, resume_after_s=None, apart=APART),
        )
        self.forward_s = forward_s if forward_s is not None else []
        self._since = 0

    async def evolve(self) -> None:
        self.search.evolve()

    async def pairs(self) -> list[tuple[Shown, Shown | None]]:
        def shown(c: Candidate) -> Shown:
            return Shown(c.genes.values, default_score(c.score, c.estimate))

        return [(shown(p), shown(c) if c is not None else None) for p, c in self.search.session.pairs()]

    async def pick(self, pair: int, side: str) -> None:
        self.search.pick(pair, side)

    async def select(self) -> None:
        self.search.select()

    async def reset(self) -> None:
        self.search.reset()

    async def add_case(self, pair: int, side: str, score: float) -> None:
        self.search.add_case((pair, side), score)

    async def add_genes(self, genes: tuple[int, ...], score: float) -> None:
        self.search.add_suggestion(genes, score)

    async def fast_forward(self) -> None:
        self._since = self.search.generations
        t0 = time.perf_counter()
        await self.search.fast_forward(FORWARD)
        self.forward_s.append(time.perf_counter() - t0)

    async def suggestions(self) -> list[Shown]:
        return [
            Shown(s.genes.values, default_score(None, s.estimate)) for s in self.search.suggestions(since=self._since)
        ]

    async def progress(self) -> tuple[int, int]:
        return self.search.session.generation, len(self.search.session.cases)


@dataclass
class Run:
    user: int
    emotion: str
    method: str
    seconds: float
    actions: int
    looks: int
    generations: int
    cases: int
    censored: bool
    quality: float
    """True distance of the kept design to the target at the stop."""
    kept: tuple[int, ...]
    counts: dict[str, float]


class Stall:
    """[Reset] after `STALL` rounds in a row with nothing that looked better than the best so far."""

    def __init__(self) -> None:
        self.best = np.inf
        self.since = 0

    def stuck(self, seen: float) -> bool:
        if seen < self.best:
            self.best, self.since = seen, 0
            return False
        self.since += 1
        if self.since >= STALL:
            self.best, self.since = np.inf, 0
            return True
        return False


class Kept:
    """The best-looking design so far: what the person keeps if time runs out."""

    def __init__(self) -> None:
        self.perceived = np.inf
        self.genes: tuple[int, ...] = ()

    def offer(self, genes: tuple[int, ...], perceived: float) -> None:
        if perceived < self.perceived:
            self.perceived, self.genes = perceived, genes


async def _finish(
    user: SimUser, emotion: str, method: str, ui: DesignUI, clock: UserTime, kept: Kept, censored: bool
) -> Run:
    generations, cases = await ui.progress()
    return Run(
        user.user,
        emotion,
        method,
        round(clock.seconds, 3),
        clock.actions,
        int(clock.counts.get("look", 0)),
        generations,
        cases,
        censored,
        user.distance(kept.genes),
        kept.genes,
        dict(clock.counts),
    )


async def selecting_all(user: SimUser, emotion: str, ui: DesignUI) -> Run:
    clock, kept, stall = UserTime(), Kept(), Stall()
    while clock.seconds < CAP_S:
        await ui.evolve()
        clock.do("button")
        seen = np.inf
        for i, (parent, child) in enumerate(await ui.pairs()):
            assert child is not None
            clock.do("look")
            dp, dc = user.perceive(parent.genes), user.perceive(child.genes)
            for cand, d in ((parent, dp), (child, dc)):
                kept.offer(cand.genes, d)
                if user.satisfied(cand.genes, d, clock):
                    kept.genes = cand.genes
                    return await _finish(user, emotion, "selecting_all", ui, clock, kept, False)
            await ui.pick(i, "child" if dc <= dp else "parent")
            clock.do("pick")
            seen = min(seen, dc)
        await ui.select()
        clock.do("button")
        if stall.stuck(seen):
            await ui.reset()
            clock.do("button")
    return await _finish(user, emotion, "selecting_all", ui, clock, kept, True)


async def fusion(user: SimUser, emotion: str, ui: DesignUI) -> Run:
    """Fig. 46: the person seeds the case base, then lets the search run and judges its suggestions."""
    clock, kept, stall = UserTime(), Kept(), Stall()

    def look(genes: tuple[int, ...]) -> tuple[float, bool]:
        d = user.perceive(genes)
        kept.offer(genes, d)
        done = user.satisfied(genes, d, clock)
        if done:
            kept.genes = genes
        return d, done

    await ui.evolve()
    clock.do("button")
    first: tuple[float, int, str, Shown] | None = None
    for i, (parent, child) in enumerate(await ui.pairs()):
        assert child is not None
        clock.do("look")
        for side, cand in (("parent", parent), ("child", child)):
            d, stop = look(cand.genes)
            if stop:
                return await _finish(user, emotion, "fusion", ui, clock, kept, False)
            if first is None or d < first[0]:
                first = (d, i, side, cand)
    assert first is not None
    best_score = user.score_of(first[0])
    await ui.add_case(first[1], first[2], best_score)
    clock.add_case(first[3].default_score, best_score)
    best_genes = first[3].genes
    while clock.seconds < CAP_S:
        await ui.fast_forward()
        clock.do("button")
        clock.wait(FORWARD_R_S)
        seen = np.inf
        top: tuple[float, Shown, float] | None = None
        suggestions = (await ui.suggestions())[:LOOKS]
        if not suggestions:
            # nothing new: the population has settled on the best case; start it afresh
            await ui.reset()
            clock.do("button")
            continue
        for suggestion in suggestions:
            # the suggestion is shown next to the best case: one look compares the two afresh
            clock.do("look")
            d, stop = look(suggestion.genes)
            if stop:
                return await _finish(user, emotion, "fusion", ui, clock, kept, False)
            best_now = user.perceive(best_genes)
            seen = min(seen, d)
            if d < best_now * (1.0 - MARGIN) and (top is None or d - best_now < top[0]):
                top = (d - best_now, suggestion, d)
        if top is not None and CHECK_TWICE:
            # before changing the case base the person looks at the two again
            clock.do("look")
            if user.perceive(top[1].genes) >= user.perceive(best_genes) * (1.0 - MARGIN):
                top = None
        if top is not None:
            # it looked better than the best case, so it scores higher: the person keeps their
            # scale consistent with what they just compared
            best_score = min(10.0, max(user.score_of(top[2]), best_score + SCORE_GRID))
            await ui.add_genes(top[1].genes, best_score)
            clock.add_case(top[1].default_score, best_score)
            best_genes = top[1].genes
        if stall.stuck(seen):
            await ui.reset()
            clock.do("button")
    return await _finish(user, emotion, "fusion", ui, clock, kept, True)


def make_users(model: UserModel, count: int, seed: int) -> list[SimUser]:
    """The same targets for every model (from `seed`); the noise level per user from the model."""
    root = np.random.default_rng(seed)
    store = DesignStore(include_defaults=True)
    shipped = {e: np.asarray(store.load(e).genes.values, dtype=float) for e in EMOTIONS}
    users = []
    for u in range(count):
        targets = {e: np.clip(shipped[e] + root.normal(0, TARGET_SD, DIMENSIONS), 0, 10) for e in EMOTIONS}
        level = root.uniform()
        users.append(SimUser(u, model, targets, float(model.low + level * (model.high - model.low))))
    return users


def study(model: UserModel, users: int, seed: int, *, show: Callable[[str], None]) -> tuple[list[Run], list[float]]:
    runs: list[Run] = []
    forward_s: list[float] = []
    population = make_users(model, users, seed)
    started = time.monotonic()
    for user in population:
        for k in range(len(EMOTIONS)):
            a, b = asyncio.run(both_arms(user, k, seed, forward_s=forward_s))
            runs += [a, b]
        show(
            f"[{model.name} {user.user + 1}/{len(population)}] selecting all "
            f"{np.mean([r.seconds for r in runs[-6::2]]):6.0f} s, fusion {np.mean([r.seconds for r in runs[-5::2]]):6.0f} s "
            f"[{time.monotonic() - started:.0f} s]"
        )
    return runs, forward_s


def session_seed(seed: int, user: int, emotion_index: int) -> int:
    return seed * 100_000 + user * 10 + emotion_index


async def both_arms(
    user: SimUser,
    emotion_index: int,
    seed: int,
    *,
    forward_s: list[float] | None = None,
    make_ui: Callable[[int], Awaitable[DesignUI]] | None = None,
) -> tuple[Run, Run]:
    """One user designs one emotion with each method: the same start, separate noise streams."""
    emotion = EMOTIONS[emotion_index]

    async def engine(session: int) -> DesignUI:
        return EngineUI(session, forward_s=forward_s)

    factory = make_ui or engine
    start = session_seed(seed, user.user, emotion_index)
    user.begin(emotion, np.random.default_rng([seed, user.user, emotion_index, 0]))
    a = await selecting_all(user, emotion, await factory(start))
    user.begin(emotion, np.random.default_rng([seed, user.user, emotion_index, 1]))
    b = await fusion(user, emotion, await factory(start))
    return a, b


METHODS = ("selecting_all", "fusion")


def per_user(runs: list[Run], method: str, key: str) -> np.ndarray:
    users = sorted({r.user for r in runs})
    return np.array(
        [np.mean([float(getattr(r, key)) for r in runs if r.user == u and r.method == method]) for u in users]
    )


def _wilcoxon(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    if np.allclose(a, b):
        return 0.0, 1.0
    result = stats.wilcoxon(a, b, alternative="two-sided")
    return float(result.statistic), float(result.pvalue)


def _bootstrap_mean_ci(x: np.ndarray, *, rounds: int = 5000, seed: int = 0) -> list[float]:
    rng = np.random.default_rng(seed)
    means = rng.choice(x, (rounds, len(x))).mean(axis=1)
    return [float(v) for v in np.percentile(means, [2.5, 97.5])]


def summarize(model: UserModel, runs: list[Run], forward_s: list[float]) -> dict[str, object]:
    sa, fu = per_user(runs, "selecting_all", "seconds"), per_user(runs, "fusion", "seconds")
    sa_a, fu_a = per_user(runs, "selecting_all", "actions"), per_user(runs, "fusion", "actions")
    sa_q, fu_q = per_user(runs, "selecting_all", "quality"), per_user(runs, "fusion", "quality")
    w, p = _wilcoxon(sa, fu)
    _, pq = _wilcoxon(sa_q, fu_q)
    diff_q = fu_q - sa_q
    return {
        "model": model.name,
        "about": model.about,
        "parameters": asdict(model),
        "users": len(sa),
        "runs_per_arm": len(runs) // 2,
        "selecting_all_seconds": float(sa.mean()),
        "fusion_seconds": float(fu.mean()),
        "ratio_seconds": float(sa.mean() / fu.mean()),
        "selecting_all_actions": float(sa_a.mean()),
        "fusion_actions": float(fu_a.mean()),
        "ratio_actions": float(sa_a.mean() / fu_a.mean()),
        "per_user_ratio_seconds_median": float(np.median(sa / fu)),
        "wilcoxon_w": w,
        "p_value": p,
        "quality": {m: float(q.mean()) for m, q in zip(METHODS, (sa_q, fu_q), strict=True)},
        "quality_difference": {
            "fusion_minus_selecting_all": float(diff_q.mean()),
            "ci95": _bootstrap_mean_ci(diff_q),
            "wilcoxon_p": pq,
        },
        "censored": {m: sum(1 for r in runs if r.method == m and r.censored) for m in METHODS},
        "looks": {m: float(per_user(runs, m, "looks").mean()) for m in METHODS},
        "generations": {m: float(per_user(runs, m, "generations").mean()) for m in METHODS},
        "fusion_cases": float(per_user(runs, "fusion", "cases").mean()),
        "by_emotion_seconds": {
            e: {m: float(np.mean([r.seconds for r in runs if r.emotion == e and r.method == m])) for m in METHODS}
            for e in EMOTIONS
        },
        "fast_forward_wall_s_median": float(np.median(forward_s)) if forward_s else None,
        "fast_forward_wall_s_max": float(np.max(forward_s)) if forward_s else None,
        "goal_met": bool(sa.mean() / fu.mean() >= 3.0 and pq > 0.05),
    }


def _study_model(name: str, users: int, seed: int, constants: dict[str, object]) -> tuple[list[Run], dict[str, object]]:
    """One user model's study (in a worker process with --jobs: the constants travel along)."""
    globals().update(constants)
    model = next(m for m in MODELS if m.name == name)

    def show(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    runs, forward_s = study(model, users, seed, show=show)
    return runs, summarize(model, runs, forward_s)


def draw(results: dict[str, tuple[list[Run], dict[str, object]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), gridspec_kw={"width_ratios": [1, 1.3, 1.1]})
    first_runs, first = results[names[0]]
    sa, fu = per_user(first_runs, "selecting_all", "seconds"), per_user(first_runs, "fusion", "seconds")
    ax = axes[0]
    for a, b in zip(sa, fu, strict=True):
        ax.plot([0, 1], [a, b], color="#999999", lw=0.8, alpha=0.7)
    ax.scatter([0] * len(sa), sa, color="#c0392b", zorder=3)
    ax.scatter([1] * len(fu), fu, color="#2471a3", zorder=3)
    ax.set_xticks([0, 1], ["selecting all", "fusion (Fig. 46)"])
    ax.set_xlim(-0.4, 1.4)
    ax.set_yscale("log")
    ax.set_ylabel("user time per design, s (KLM; mean of 3 emotions)")
    ax.set_title(
        f"{names[0]} model, n = {first['users']} users: {first['selecting_all_seconds']:.0f} s vs "
        f"{first['fusion_seconds']:.0f} s\nratio {first['ratio_seconds']:.2f}, Wilcoxon p = {first['p_value']:.1e}",
        fontsize=9,
    )
    ax = axes[1]
    x = np.arange(len(names))
    sec = [[results[n][1][f"{m}_seconds"] for n in names] for m in METHODS]
    ax.bar(x - 0.2, sec[0], 0.4, color="#c0392b", alpha=0.7, label="selecting all")
    ax.bar(x + 0.2, sec[1], 0.4, color="#2471a3", alpha=0.7, label="fusion")
    for i, n in enumerate(names):
        ax.text(i, max(sec[0][i], sec[1][i]) * 1.03, f"{results[n][1]['ratio_seconds']:.1f}x", ha="center", fontsize=9)
    ax.axhline(264, color="#c0392b", ls=":", lw=1)
    ax.axhline(90, color="#2471a3", ls=":", lw=1)
    ax.text(len(names) - 0.5, 264, "thesis 264 s", color="#c0392b", fontsize=7, va="bottom", ha="right")
    ax.text(len(names) - 0.5, 90, "thesis 90 s", color="#2471a3", fontsize=7, va="bottom", ha="right")
    ax.set_xticks(x, names, fontsize=8)
    ax.set_ylabel("mean user time per design, s")
    ax.set_title("user models: time (ratio selecting all / fusion)", fontsize=9)
    ax.legend(fontsize=8)
    ax = axes[2]
    for k, (m, c) in enumerate((("selecting_all", "#c0392b"), ("fusion", "#2471a3"))):
        data = [[r.quality for r in results[n][0] if r.method == m] for n in names]
        box = ax.boxplot(data, positions=x + (k - 0.5) * 0.4, widths=0.35, patch_artist=True, showfliers=False)
        for patch in box["boxes"]:
            patch.set_facecolor(c)
            patch.set_alpha(0.45)
    ax.axhline(SATISFIED, color="#555555", ls="--", lw=0.8)
    ax.set_xticks(x, names, fontsize=8)
    ax.set_ylabel("true distance of the kept design at the stop")
    ax.set_title(f"final quality (lower is better; dashed: the person's threshold {SATISFIED:g})", fontsize=9)
    fig.suptitle("thesis 6.4 with simulated users on babi.design: time by the Keystroke-Level Model", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--users", type=int, default=30)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"users' seed (tuning used {TUNING_SEED})")
    parser.add_argument("--models", default=",".join(m.name for m in MODELS), help="comma-separated user models")
    parser.add_argument("--png", type=Path, default=PNG)
    parser.add_argument("--no-png", action="store_true")
    parser.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="change a constant")
    parser.add_argument("--jobs", type=int, default=1, help="user models studied in parallel processes")
    args = parser.parse_args(argv)
    if args.users < 2:
        parser.error("--users must be at least 2 (a paired test)")
    for item in args.set:
        name, _, value = item.partition("=")
        if name not in TUNABLE:
            parser.error(f"--set {item}: not a constant (choose from {', '.join(TUNABLE)})")
        globals()[name] = type(globals()[name])(value)
    by_name = {m.name: m for m in MODELS}
    chosen = [n.strip() for n in args.models.split(",") if n.strip()]
    unknown = [n for n in chosen if n not in by_name]
    if unknown:
        parser.error(f"--models: unknown {', '.join(unknown)} (known: {', '.join(by_name)})")

    started = time.monotonic()
    results: dict[str, tuple[list[Run], dict[str, object]]] = {}
    constants = {k: globals()[k] for k in TUNABLE}
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {name: pool.submit(_study_model, name, args.users, args.seed, constants) for name in chosen}
            for name in chosen:
                results[name] = futures[name].result()
    else:
        for name in chosen:
            results[name] = _study_model(name, args.users, args.seed, constants)
    models = [summary for _, summary in results.values()]
    head = models[0]
    out: dict[str, object] = {
        **{
            k: head[k]
            for k in (
                "selecting_all_seconds",
                "fusion_seconds",
                "ratio_seconds",
                "selecting_all_actions",
                "fusion_actions",
                "ratio_actions",
            )
        },
        "p_value": head["p_value"],
        "quality": head["quality"],
        "censored": head["censored"],
        "primary_model": head["model"],
        "models": models,
        "goal_met_every_model": all(bool(m["goal_met"]) for m in models),
        "seed": args.seed,
        "tuning_seed": TUNING_SEED,
        "users": args.users,
        "constants": {k: globals()[k] for k in TUNABLE} | {"FORWARD_R_S": FORWARD_R_S},
        "klm_seconds": KLM_S,
        "action_operators": {**ACTION_OPERATORS, "add_case": ADD_CASE_OPERATORS},
        "wall_s": round(time.monotonic() - started, 1),
    }
    if not args.no_png:
        draw(results, args.png)
        out["png"] = str(args.png)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"{'model':13s} {'sel.all s':>9s} {'fusion s':>9s} {'ratio':>6s} {'act.ratio':>9s} {'Wilcoxon p':>10s} "
            f"{'quality sa/fu':>14s} {'q p':>6s} {'censored':>9s}"
        )
        for m in models:
            q, c = m["quality"], m["censored"]
            print(
                f"{m['model']:13s} {m['selecting_all_seconds']:9.0f} {m['fusion_seconds']:9.0f} "
                f"{m['ratio_seconds']:6.2f} {m['ratio_actions']:9.2f} {m['p_value']:10.2e} "
                f"{q['selecting_all']:6.2f}/{q['fusion']:<7.2f} {m['quality_difference']['wilcoxon_p']:6.2f} "  # type: ignore[index]
                f"{c['selecting_all']:>4d}/{c['fusion']:<4d}"  # type: ignore[index]
            )
        print(f"users {args.users} (seed {args.seed}), wall {out['wall_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
