"""Fig. 46: the non-IEC search that runs while the person does nothing and yields when they act.

Thesis 5.2: the method "performs Non-IEC search and suggestion of solution candidates unless a
user make operation. In Non-IEC search individuals are evaluated using a case base". The
person can stop the search at any time, edit any individual's genes and score (an edited,
scored individual becomes a case), re-evaluate cases, or pick in pairs.

`AutoSearch` owns a `DesignSession` and is the only way a UI operates it, so it knows when the
person acts. While it is on and the case base holds a case, a background task runs one
generation every `pace_s` seconds (a pace a person can follow on screen): the pending picks
(if any) and otherwise the fitness decide each pair, and the fitness is the person's score or
else the case-base estimate (thesis eq. 1, `babi.design.cases`), then DE makes the next
children. Any operation of the person - stop, a pick, an edit of genes or score, adding or
re-evaluating a case, reset, a press of Evolving or Selection - takes over before the next
generation: a generation is a few milliseconds of synchronous work, so an operation never
finds one half done, and the search does not start another until the person has been idle
for `resume_after_s` (or, with `resume_after_s=None`, until they switch it on again).
`fast_forward(n)` runs n generations at once for a person who does not want to watch.

Every generation the search remembers the (rounded) designs it produced; `suggestions()`
are the best of them by the current estimate that are not cases already: what it offers the
person to look at, score or keep. The search's steps are logged in the session log like the
person's (``"by": "search"``), so `DesignSession.replay` re-runs them too.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from babi.design.genes import Genes
from babi.design.session import SIDES, Candidate, DesignSession, PairDecision, Side, Slot
from babi.errors import DesignError

log = logging.getLogger(__name__)


class SearchState(enum.StrEnum):
    OFF = "off"
    """The person has not switched the search on, or stopped it."""
    NO_CASES = "no_cases"
    """On, but the case base is empty: there is nothing to evaluate individuals with."""
    RUNNING = "running"
    YIELDED = "yielded"
    """On, but the person is operating; it resumes after they have been idle a while."""


@dataclass(frozen=True, slots=True)
class SearchConfig:
    pace_s: float = 1.0
    """Seconds between generations while the person watches."""
    resume_after_s: float | None = 5.0
    """Idle seconds after a person's operation before the search goes on; None: only when
    switched on again."""
    suggestions: int = 5
    memory: int = 5000
    """How many distinct designs the search remembers as possible suggestions."""
    apart: float = 2.5
    """Suggest only designs at least this far (Euclidean, in gene steps) from every case: a
    suggestion should differ visibly from what the person has judged (chosen with simulated
    users on tuning seeds, benchmarks/iec_study.py)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.pace_s) and self.pace_s >= 0):
            raise DesignError(f"search pace must be >= 0 seconds, got {self.pace_s!r}")
        if self.resume_after_s is not None and not (math.isfinite(self.resume_after_s) and self.resume_after_s >= 0):
            raise DesignError(f"search resume_after_s must be >= 0 seconds or None, got {self.resume_after_s!r}")
        if self.suggestions < 1 or self.memory < 1:
            raise DesignError("the search needs room for at least one suggestion")


@dataclass(frozen=True, slots=True)
class Suggestion:
    genes: Genes
    estimate: float
    generation: int
    """The search generation that first produced it."""

    def as_dict(self) -> dict[str, object]:
        return {"genes": list(self.genes.values), "estimate": self.estimate, "generation": self.generation}


Listener = Callable[[str], None]


class AutoSearch:
    """The person's operations on a design session, plus the search that runs between them."""

    def __init__(
        self,
        session: DesignSession,
        config: SearchConfig | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.session = session
        self.config = config or SearchConfig()
        self.picks: dict[int, Side] = {}
        self.generations = 0
        """Generations the search ran (not the person's)."""
        self._clock = clock
        self._on = False
        self._yielded = False
        self._last_user = -math.inf
        self._last_step = -math.inf
        self._operations = 0
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._listeners: list[Listener] = []
        self._found: OrderedDict[tuple[int, ...], int] = OrderedDict()

    # --- what a UI shows ---------------------------------------------------------------

    @property
    def state(self) -> SearchState:
        if not self._on:
            return SearchState.OFF
        if not len(self.session.cases):
            return SearchState.NO_CASES
        if self._yielded:
            return SearchState.YIELDED
        return SearchState.RUNNING

    @property
    def on(self) -> bool:
        return self._on

    def suggestions(self, count: int | None = None, *, since: int = 0, apart: float | None = None) -> list[Suggestion]:
        """The best designs the search produced, by the current estimate, leaving out cases.

        `since`: only designs first produced in that search generation or later (what is new
        since the person last looked). `apart`: only designs at least that far from every
        case (default `SearchConfig.apart`), so that a suggestion differs visibly from what
        the person has already judged.
        """
        k = self.config.suggestions if count is None else count
        least = self.config.apart if apart is None else apart
        cases = self.session.cases
        found = []
        for g, n in reversed(self._found.items()):  # in the order found: the newest last
            if n < since:
                break
            found.append((g, n))
        found.reverse()
        if not len(cases) or not found:
            return []
        genes = np.array([g for g, _ in found], dtype=float)
        case_genes = np.array([c.genes for c in cases], dtype=float)
        scores = np.array([c.score for c in cases], dtype=float)
        d = np.sqrt(((genes[:, None, :] - case_genes[None, :, :]) ** 2).sum(axis=-1))
        nearest = d.argmin(axis=1)
        nearest_d = d[np.arange(len(genes)), nearest]
        dmax = self.session.dmax()
        factor = np.ones(len(genes)) if dmax <= 0 else np.clip((dmax - nearest_d) / dmax, 0.0, 1.0)
        estimate = factor * scores[nearest]
        generation = np.array([n for _, n in found])
        fresh = (nearest_d > 0) & (nearest_d >= least)
        order = sorted(np.flatnonzero(fresh), key=lambda i: (-estimate[i], -generation[i]))[:k]
        return [
            Suggestion(Genes(tuple(int(v) for v in genes[i])), float(estimate[i]), int(generation[i])) for i in order
        ]

    def add_listener(self, listener: Listener) -> Callable[[], None]:
        """`listener(what)` after every change: ``"generation"``, ``"operation"`` or ``"state"``."""
        self._listeners.append(listener)
        return lambda: self._listeners.remove(listener) if listener in self._listeners else None

    # --- lifecycle ----------------------------------------------------------------------

    async def start(self) -> None:
        if self._task is None or self._task.done():
            self._task = asyncio.create_task(self.run(), name="babi-design-search")

    async def aclose(self) -> None:
        task, self._task = self._task, None
        if task is not None and not task.done():
            task.cancel()
            await asyncio.wait({task})

    async def __aenter__(self) -> AutoSearch:
        await self.start()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.aclose()

    async def run(self) -> None:
        """One generation whenever one is due; otherwise sleep until one is, or until woken."""
        while True:
            delay = self._delay(self._clock())
            if delay is None:
                await self._wake.wait()
            elif delay > 0:
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(delay):
                        await self._wake.wait()
            self._wake.clear()
            now = self._clock()
            if self._yielded and self._idle_enough(now):
                self._yielded = False
                self._notify("state")
            if self._due(now):
                try:
                    self.step()
                except DesignError:
                    log.exception("design search step failed; switching the search off")
                    self._on = False
                    self._notify("state")

    # --- the search ---------------------------------------------------------------------

    def step(self) -> bool:
        """One non-IEC generation: the pending picks or the fitness decide, DE makes children.

        False (and nothing changes) when the case base is empty.
        """
        s = self.session
        if not len(s.cases):
            return False
        if s.children is None:
            s.evolve(by="search")
        self._remember()
        s.select(dict(self.picks), by="search")
        self.picks.clear()
        s.evolve(by="search")
        self._remember()
        self.generations += 1
        self._last_step = self._clock()
        self._notify("generation")
        return True

    async def fast_forward(self, generations: int) -> int:
        """Run up to `generations` at once; an operation of the person meanwhile ends it early."""
        if not 1 <= generations <= 10_000:
            raise DesignError(f"fast-forward takes 1..10000 generations, got {generations!r}")
        started = self._operations
        done = 0
        while done < generations and self._operations == started and self.step():
            done += 1
            await asyncio.sleep(0)
        return done

    def start_search(self) -> None:
        self._on = True
        self._yielded = False
        self._last_step = -math.inf
        self.session.note("search", on=True)
        self._changed("state")

    def stop_search(self) -> None:
        """The person's stop: the search stays off until switched on again."""
        self._operations += 1
        self._on = False
        self._yielded = False
        self.session.note("search", on=False)
        self._changed("state")

    # --- the person's operations --------------------------------------------------------

    def evolve(self) -> list[Candidate]:
        self._took_over()
        self.picks.clear()
        out = self.session.evolve()
        self._remember()
        self._changed("operation")
        return out

    def pick(self, pair: int, side: str | None) -> None:
        """Tick a pair's checkbox (None clears it); [Selection] or the search uses the picks."""
        self._took_over()
        if isinstance(pair, bool) or not isinstance(pair, int) or not 0 <= pair < self.session.size:
            raise DesignError(f"pick for pair {pair!r}: pairs are 0..{self.session.size - 1}")
        if self.session.children is None:
            raise DesignError("nothing to pick from: evolve first (there are no children)")
        if side is None:
            self.picks.pop(pair, None)
        elif side in SIDES:
            self.picks[pair] = "parent" if side == "parent" else "child"
        else:
            raise DesignError(f"pick for pair {pair}: must be 'parent' or 'child', got {side!r}")
        self._changed("operation")

    def select(self, picks: Mapping[int, str] | None = None) -> list[PairDecision]:
        self._took_over()
        merged: dict[int, str] = {**self.picks, **(picks or {})}
        decisions = self.session.select(merged)
        self.picks.clear()
        self._changed("operation")
        return decisions

    def score(self, slot: Slot | tuple[int, str], value: float | None) -> None:
        self._took_over()
        self.session.score(slot, value)
        self._changed("operation")

    def add_case(self, slot: Slot | tuple[int, str], score: float) -> int:
        self._took_over()
        index = self.session.add_case(slot, score)
        self._changed("operation")
        return index

    def add_suggestion(self, genes: Genes | Sequence[int], score: float) -> int:
        """Keep a suggestion (or any design) as a case with the person's score."""
        self._took_over()
        index = self.session.add_design_case(genes, score)
        self._changed("operation")
        return index

    def edit(self, slot: Slot | tuple[int, str], genes: Genes | Sequence[int], score: float | None = None) -> None:
        self._took_over()
        self.session.edit(slot, genes, score)
        self._changed("operation")

    def rescore_case(self, index: int, score: float) -> None:
        self._took_over()
        self.session.rescore_case(index, score)
        self._changed("operation")

    def remove_case(self, index: int) -> None:
        self._took_over()
        self.session.remove_case(index)
        self._changed("operation")

    def reset(self) -> None:
        self._took_over()
        self.picks.clear()
        self.session.reset()
        self._changed("operation")

    # --- internals ------------------------------------------------------------------------

    def _took_over(self) -> None:
        self._operations += 1
        self._last_user = self._clock()
        if self._on:
            self._yielded = True

    def _idle_enough(self, now: float) -> bool:
        after = self.config.resume_after_s
        return after is not None and now - self._last_user >= after

    def _due(self, now: float) -> bool:
        return (
            self._on
            and len(self.session.cases) > 0
            and not self._yielded
            and now - self._last_step >= self.config.pace_s
        )

    def _delay(self, now: float) -> float | None:
        if not self._on or not len(self.session.cases):
            return None
        if self._yielded:
            after = self.config.resume_after_s
            return None if after is None else max(0.0, self._last_user + after - now)
        return max(0.0, self._last_step + self.config.pace_s - now)

    def _remember(self) -> None:
        for row in self.session.shown().astype(int).tolist():
            genes = tuple(row)
            if genes in self._found:
                continue
            self._found[genes] = self.generations
            if len(self._found) > self.config.memory:
                self._found.popitem(last=False)

    def _changed(self, what: str) -> None:
        self._wake.set()
        self._notify(what)

    def _notify(self, what: str) -> None:
        for listener in list(self._listeners):
            try:
                listener(what)
            except Exception:
                log.exception("design search listener %r failed", listener)
