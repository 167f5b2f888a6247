"""A design session: the thesis' operations (5.2, 5.5) as a plain API a UI or a test calls.

The session holds the parents, the children of the last `evolve()`, the person's scores and a
case base. `select()` keeps one of each parent/child pair: the person's pick where there is one;
otherwise the candidate with the better score, where a candidate's score is the person's own if
given, else the case-base estimate (thesis eq. 1, see `babi.design.cases`); where neither side
has either, the parent stays. On a tie of scores the child wins (DE's usual "not worse"
rule, so a population can drift across flat ground).

Genes are real numbers inside DE; what the person sees, edits, scores and adds to the case base
is the rounded integer design (thesis 5.3), so estimates and distances use the rounded genes.

Every action is appended to a JSON-lines log with its time, with enough detail (seed, the
population after each step) that `DesignSession.replay(log)` re-runs the session and checks
that every step came out the same. Steps the automatic non-IEC search takes
(`babi.design.autosearch`) are logged like the person's with ``"by": "search"``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from babi.design.cases import Case, CaseBase, check_score, estimate_scores, max_distance
from babi.design.de import Bounds, DEConfig, initial_population, make_children, round_genes
from babi.design.genes import DIMENSIONS, GENE_BOUNDS, Genes
from babi.errors import DesignError

Side = Literal["parent", "child"]
SIDES: tuple[Side, ...] = ("parent", "child")
Reason = Literal["user", "score", "estimate", "kept"]
Actor = Literal["user", "search"]
LOG_SCHEMA = "babi.design.session"
LOG_VERSION = 1


@dataclass(frozen=True, slots=True)
class Slot:
    """One candidate on screen: pair `pair` (0-based), the parent or the child."""

    pair: int
    side: Side

    @classmethod
    def of(cls, value: Slot | tuple[int, str]) -> Slot:
        if isinstance(value, Slot):
            return value
        try:
            pair, side = value
        except (TypeError, ValueError):
            raise DesignError(f"a candidate is (pair index, 'parent' or 'child'), got {value!r}") from None
        if side not in SIDES:
            raise DesignError(f"candidate side must be 'parent' or 'child', got {side!r}")
        if isinstance(pair, bool) or not isinstance(pair, int):
            raise DesignError(f"pair index must be a whole number, got {pair!r}")
        return cls(pair, side)

    def __str__(self) -> str:
        return f"{self.side} {self.pair}"


@dataclass(frozen=True, slots=True)
class Candidate:
    slot: Slot
    x: tuple[float, ...]
    genes: Genes
    score: float | None
    estimate: float | None

    @property
    def fitness(self) -> float | None:
        """What the system selects by: the person's score, else the estimate."""
        return self.score if self.score is not None else self.estimate


@dataclass(frozen=True, slots=True)
class PairDecision:
    pair: int
    winner: Side
    reason: Reason


class SessionLog:
    """Append-only JSON lines, one per action, flushed as written."""

    def __init__(self, path: str | Path, *, clock: Callable[[], float] = time.time) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._clock = clock
        self._start = clock()

    def write(self, action: str, **fields: Any) -> None:
        now = self._clock()
        record = {"t": now, "elapsed_s": round(now - self._start, 6), "action": action, **fields}
        with self.path.open("a", encoding="utf-8") as handle:
            handle.write(json.dumps(record, separators=(",", ":")) + "\n")
            handle.flush()


class DesignSession:
    def __init__(
        self,
        *,
        seed: int | None = None,
        config: DEConfig = DEConfig(),
        bounds: Bounds = GENE_BOUNDS,
        cases: CaseBase | None = None,
        log: str | Path | SessionLog | None = None,
        around: Sequence[float] | None = None,
        sigma: float | None = None,
        name: str = "",
    ) -> None:
        if bounds.dimensions != DIMENSIONS:
            raise DesignError(f"a design session needs {DIMENSIONS} gene bounds, got {bounds.dimensions}")
        self.seed = int(np.random.SeedSequence().entropy % 2**63) if seed is None else int(seed)  # type: ignore[operator]
        self.config = config
        self.bounds = bounds
        self.cases = cases if cases is not None else CaseBase(DIMENSIONS)
        if self.cases.dimensions != DIMENSIONS:
            raise DesignError(f"the case base has {self.cases.dimensions} genes per case, need {DIMENSIONS}")
        self.around = None if around is None else tuple(float(v) for v in bounds.check(around, what="initial design"))
        self.sigma = sigma
        self.name = name
        self.log = log if isinstance(log, SessionLog) or log is None else SessionLog(log)
        self.rng = np.random.default_rng(self.seed)
        self.generation = 0
        self.parents = self._initial()
        self.parent_scores: list[float | None] = [None] * config.population
        self.children: np.ndarray | None = None
        self.child_scores: list[float | None] = [None] * config.population
        self._log(
            "start",
            schema=LOG_SCHEMA,
            version=LOG_VERSION,
            name=name,
            seed=self.seed,
            config={"population": config.population, "f": config.f, "cr": config.cr, "boundary": config.boundary},
            bounds={"low": list(bounds.low), "high": list(bounds.high)},
            around=list(self.around) if self.around is not None else None,
            sigma=sigma,
            cases=[c.as_dict() for c in self.cases],
            parents=self.parents.tolist(),
        )

    # --- what a UI shows ---------------------------------------------------------------

    @property
    def size(self) -> int:
        return self.config.population

    def candidate(self, slot: Slot | tuple[int, str], *, dmax: float | None = None) -> Candidate:
        s = self._slot(slot)
        x = self._vector(s)
        genes = self._genes(x)
        score = (self.parent_scores if s.side == "parent" else self.child_scores)[s.pair]
        estimate = None
        if len(self.cases):
            estimate = self.cases.estimate(genes.values, self.dmax() if dmax is None else dmax)
        return Candidate(s, tuple(float(v) for v in x), genes, score, estimate)

    def pairs(self) -> list[tuple[Candidate, Candidate | None]]:
        """The 10 pairs on screen, estimated together (one dmax, one distance matrix)."""
        shown = self.shown()
        estimates: list[float | None] = [None] * len(shown)
        if len(self.cases):
            points = np.vstack([shown, np.asarray([c.genes for c in self.cases], dtype=float)])
            estimates = estimate_scores(shown, self.cases, max_distance(points)).tolist()
        vectors = self.parents if self.children is None else np.vstack([self.parents, self.children])
        made = [
            Candidate(
                Slot(i % self.size, "parent" if i < self.size else "child"),
                tuple(x),
                Genes.trusted(tuple(g)),
                (self.parent_scores if i < self.size else self.child_scores)[i % self.size],
                estimates[i],
            )
            for i, (x, g) in enumerate(zip(vectors.tolist(), shown.astype(int).tolist(), strict=True))
        ]
        children = made[self.size :] if self.children is not None else [None] * self.size
        return list(zip(made[: self.size], children, strict=True))

    def dmax(self) -> float:
        """Largest distance among the rounded parents, children and cases (see cases.py)."""
        points: list[Sequence[float]] = [*self.shown(), *(c.genes for c in self.cases)]
        return max_distance(points)

    def shown(self) -> np.ndarray:
        """The rounded parents (then children, if any), as the person sees them."""
        x = self.parents if self.children is None else np.vstack([self.parents, self.children])
        out: np.ndarray = np.clip(np.rint(x), np.ceil(self.bounds.lo), np.floor(self.bounds.hi))
        return out

    # --- the operations ----------------------------------------------------------------

    def evolve(self, *, by: Actor = "user") -> list[Candidate]:
        """[Evolving]: a child for every parent (DE/rand/1/bin); replaces unselected children."""
        self.children = make_children(self.rng, self.parents, self.bounds, self.config)
        self.child_scores = [None] * self.size
        self._log("evolve", by=by, generation=self.generation, children=self.children.tolist())
        return [child for _, child in self.pairs() if child is not None]

    def select(self, picks: Mapping[int, str] | None = None, *, by: Actor = "user") -> list[PairDecision]:
        """[Selection]: keep one of each pair; the kept one becomes the parent."""
        if self.children is None:
            raise DesignError("nothing to select: evolve first (there are no children)")
        chosen = self._check_picks(picks or {})
        pairs = self.pairs()
        decisions: list[PairDecision] = []
        for i, (parent, child) in enumerate(pairs):
            assert child is not None
            decisions.append(_decide(i, parent, child, chosen.get(i)))
        for d in decisions:
            if d.winner == "child":
                self.parents[d.pair] = self.children[d.pair]
                self.parent_scores[d.pair] = self.child_scores[d.pair]
        self.children = None
        self.child_scores = [None] * self.size
        self.generation += 1
        self._log(
            "select",
            by=by,
            generation=self.generation,
            picks={str(k): v for k, v in sorted(chosen.items())},
            decisions=[[d.winner, d.reason] for d in decisions],
            parents=self.parents.tolist(),
        )
        return decisions

    def score(self, slot: Slot | tuple[int, str], value: float | None) -> None:
        """The person's score for a candidate (0..10), or None to withdraw it."""
        s = self._slot(slot)
        v = None if value is None else check_score(value, what=f"score of {s}")
        self._vector(s)
        (self.parent_scores if s.side == "parent" else self.child_scores)[s.pair] = v
        self._log("score", slot=[s.pair, s.side], value=v)

    def add_case(self, slot: Slot | tuple[int, str], score: float) -> int:
        """Store the candidate's (rounded) design with a score in the case base; it keeps the score."""
        s = self._slot(slot)
        genes = self._genes(self._vector(s))
        value = check_score(score, what=f"score of {s}")
        index = self.cases.add(genes.values, value)
        (self.parent_scores if s.side == "parent" else self.child_scores)[s.pair] = value
        self._log("add_case", slot=[s.pair, s.side], genes=list(genes.values), score=value, index=index)
        return index

    def add_design_case(self, genes: Genes | Sequence[int], score: float) -> int:
        """Store a design that is not on screen (a suggestion of the automatic search) as a case."""
        g = genes if isinstance(genes, Genes) else Genes.of(genes)
        value = check_score(score, what="score of the case")
        index = self.cases.add(g.values, value)
        self._log("add_case", slot=None, genes=list(g.values), score=value, index=index)
        return index

    def note(self, action: str, **fields: Any) -> None:
        """Log something that changes no state (the search switched on or off, a design saved);
        replay skips it."""
        if action not in _NOTES:
            raise DesignError(f"{action!r} is not a note (notes: {', '.join(sorted(_NOTES))})")
        self._log(action, **fields)

    def edit(self, slot: Slot | tuple[int, str], genes: Genes | Sequence[int], score: float | None = None) -> None:
        """Set a candidate's genes; with a score, also store it as a case (thesis 5.2).

        Without a score the candidate's old score is dropped: it judged another design.
        """
        s = self._slot(slot)
        g = genes if isinstance(genes, Genes) else Genes.of(genes)
        x = self.bounds.check(g.values, what=f"edit of {s}")
        self._vector(s)[:] = x
        value = None if score is None else check_score(score, what=f"score of {s}")
        (self.parent_scores if s.side == "parent" else self.child_scores)[s.pair] = value
        index = self.cases.add(g.values, value) if value is not None else None
        self._log("edit", slot=[s.pair, s.side], genes=list(g.values), score=value, case_index=index)

    def rescore_case(self, index: int, score: float) -> None:
        value = check_score(score, what=f"score of case {index}")
        self.cases.rescore(index, value)
        self._log("rescore_case", index=index, score=value)

    def remove_case(self, index: int) -> None:
        self.cases.remove(index)
        self._log("remove_case", index=index)

    def reset(self) -> None:
        """[Reset]: a fresh population (the RNG stream goes on); the case base stays."""
        self.parents = self._initial()
        self.parent_scores = [None] * self.size
        self.children = None
        self.child_scores = [None] * self.size
        self.generation = 0
        self._log("reset", parents=self.parents.tolist())

    def best(self) -> Candidate:
        """The parent with the best score or estimate (the first parent if none has either)."""
        parents = [self.candidate((i, "parent")) for i in range(self.size)]
        scored = [c for c in parents if c.fitness is not None]
        if not scored:
            return parents[0]
        return max(scored, key=lambda c: c.fitness or 0.0)

    # --- replay -------------------------------------------------------------------------

    @classmethod
    def replay(cls, path: str | Path) -> DesignSession:
        """Re-run a logged session from its seed; a step that comes out different is an error."""
        p = Path(path)
        try:
            lines = p.read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise DesignError(f"{p}: cannot read session log: {exc}") from None
        records: list[dict[str, Any]] = []
        for number, line in enumerate(lines, start=1):
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise DesignError(f"{p}, line {number}: not JSON: {exc}") from None
        if not records or records[0].get("action") != "start" or records[0].get("schema") != LOG_SCHEMA:
            raise DesignError(f"{p}: not a babi design session log (no start record)")
        head = records[0]
        if head.get("version", 0) > LOG_VERSION:
            raise DesignError(f"{p}: session log version {head['version']} is newer than this babi ({LOG_VERSION})")
        cases = CaseBase(DIMENSIONS, [Case(tuple(c["genes"]), c["score"], c.get("added", 0.0)) for c in head["cases"]])
        cfg = head["config"]
        session = cls(
            seed=head["seed"],
            config=DEConfig(cfg["population"], cfg["f"], cfg["cr"], cfg["boundary"]),
            bounds=Bounds(tuple(head["bounds"]["low"]), tuple(head["bounds"]["high"])),
            cases=cases,
            around=head["around"],
            sigma=head["sigma"],
            name=head.get("name", ""),
        )
        _same(p, 1, "parents", session.parents, head["parents"])
        for number, rec in enumerate(records[1:], start=2):
            action = rec.get("action")
            if action == "evolve":
                session.evolve()
                assert session.children is not None
                _same(p, number, "children", session.children, rec["children"])
            elif action == "select":
                session.select({int(k): v for k, v in rec["picks"].items()})
                _same(p, number, "parents", session.parents, rec["parents"])
            elif action == "score":
                session.score(tuple(rec["slot"]), rec["value"])
            elif action == "add_case":
                if rec["slot"] is None:
                    session.add_design_case(rec["genes"], rec["score"])
                else:
                    session.add_case(tuple(rec["slot"]), rec["score"])
            elif action == "edit":
                session.edit(tuple(rec["slot"]), rec["genes"], rec["score"])
            elif action == "rescore_case":
                session.rescore_case(rec["index"], rec["score"])
            elif action == "remove_case":
                session.remove_case(rec["index"])
            elif action == "reset":
                session.reset()
                _same(p, number, "parents", session.parents, rec["parents"])
            elif action in _NOTES:
                continue
            else:
                raise DesignError(f"{p}, line {number}: unknown action {action!r}")
        return session

    # --- internals ------------------------------------------------------------------------

    def _initial(self) -> np.ndarray:
        return initial_population(self.rng, self.bounds, self.size, around=self.around, sigma=self.sigma)

    def _slot(self, slot: Slot | tuple[int, str]) -> Slot:
        s = Slot.of(slot)
        if not 0 <= s.pair < self.size:
            raise DesignError(f"no pair {s.pair}: pairs are 0..{self.size - 1}")
        return s

    def _vector(self, s: Slot) -> np.ndarray:
        rows = self.parents if s.side == "parent" else self.children
        if rows is None:
            raise DesignError(f"there is no {s}: evolve first")
        row: np.ndarray = rows[s.pair]
        return row

    def _genes(self, x: np.ndarray) -> Genes:
        return Genes(round_genes(x, self.bounds))

    def _check_picks(self, picks: Mapping[int, str]) -> dict[int, Side]:
        out: dict[int, Side] = {}
        for pair, side in picks.items():
            if isinstance(pair, bool) or not isinstance(pair, int) or not 0 <= pair < self.size:
                raise DesignError(f"pick for pair {pair!r}: pairs are 0..{self.size - 1}")
            if side not in SIDES:
                raise DesignError(f"pick for pair {pair}: must be 'parent' or 'child', got {side!r}")
            out[pair] = side
        return out

    def _log(self, action: str, **fields: Any) -> None:
        if self.log is not None:
            self.log.write(action, **fields)


_NOTES = frozenset({"search", "save"})


def _decide(pair: int, parent: Candidate, child: Candidate, pick: Side | None) -> PairDecision:
    if pick is not None:
        return PairDecision(pair, pick, "user")
    if parent.score is not None and child.score is not None:
        return PairDecision(pair, "child" if child.score >= parent.score else "parent", "score")
    p, c = parent.fitness, child.fitness
    if p is None or c is None:
        return PairDecision(pair, "parent", "kept")
    reason: Reason = "score" if parent.score is not None or child.score is not None else "estimate"
    return PairDecision(pair, "child" if c >= p else "parent", reason)


def _same(path: Path, line: int, what: str, got: np.ndarray, logged: Any) -> None:
    if not np.array_equal(got, np.asarray(logged, dtype=float)):
        raise DesignError(f"{path}, line {line}: replay diverged: the {what} differ from the log")
