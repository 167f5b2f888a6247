"""The case base: designs a person liked, with their scores, and the estimate they give (thesis 5.4).

The estimate of an unscored candidate C is thesis eq. 1:

    P^(C) = (dmax - d(C, C')) / dmax * P(C')

with C' the case nearest to C (Euclidean distance d over the genes) and P(C') its score. The
thesis says only that dmax is "a maximum of the distances between individuals"; here dmax is
the largest pairwise distance within the set of everything the session currently knows: the
parents, the children and the cases (`max_distance` over their union). Since C and C' are
both in that set, d(C, C') <= dmax and the factor lies in [0, 1]: a candidate on a case gets
that case's score, the farthest-apart individual gets 0. Edge cases:

- no case: there is no estimate (`None`); the caller falls back (the parent stays);
- dmax = 0 (every individual identical): the candidate coincides with its nearest case, so
  the estimate is that case's score;
- a candidate outside the set used for dmax (d > dmax): the factor is clipped to 0.

Scores live on a 0..10 scale, like the genes, and must not be negative (a negative score
would make candidates nearer the case look worse).

The file is JSON with a schema name and version, replaced atomically on every change.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from babi.design.atomic_file import remove_stale_temps, write_atomic
from babi.design.document import read_document, read_text
from babi.errors import DesignError

SCHEMA = "babi.design.cases"
SCHEMA_VERSION = 1
SCORE_MIN = 0.0
SCORE_MAX = 10.0


def check_score(value: object, *, what: str = "score") -> float:
    try:
        score = float(value)  # type: ignore[arg-type]  # anything float() takes; the rest is refused below
    except (TypeError, ValueError):
        raise DesignError(f"{what} must be a number from {SCORE_MIN:g} to {SCORE_MAX:g}, got {value!r}") from None
    if not math.isfinite(score) or not SCORE_MIN <= score <= SCORE_MAX:
        raise DesignError(f"{what} must be from {SCORE_MIN:g} to {SCORE_MAX:g}, got {value!r}")
    return score


@dataclass(frozen=True, slots=True)
class Case:
    genes: tuple[float, ...]
    score: float
    added: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"genes": list(self.genes), "score": self.score, "added": self.added}


def max_distance(points: Iterable[Sequence[float]]) -> float:
    """The largest pairwise Euclidean distance in `points` (0 for fewer than two)."""
    x = np.asarray(list(points), dtype=float)
    if len(x) < 2:
        return 0.0
    diff = x[:, None, :] - x[None, :, :]
    return float(np.sqrt((diff * diff).sum(axis=-1)).max())


def estimate_score(candidate: Sequence[float], cases: Sequence[Case], dmax: float) -> float | None:
    """Thesis eq. 1 for one candidate; `None` when there is no case."""
    if not cases:
        return None
    c = np.asarray(candidate, dtype=float)
    genes = np.asarray([case.genes for case in cases], dtype=float)
    distances = np.sqrt(((genes - c) ** 2).sum(axis=1))
    nearest = int(np.argmin(distances))
    score = cases[nearest].score
    if dmax <= 0.0:
        return score
    factor = max(0.0, (dmax - float(distances[nearest])) / dmax)
    return factor * score


def estimate_scores(candidates: np.ndarray, cases: Sequence[Case], dmax: float) -> np.ndarray:
    """Eq. 1 for many candidates (rows) at once; the same numbers as `estimate_score`."""
    if not cases:
        raise DesignError("no case to estimate from")
    genes = np.asarray([case.genes for case in cases], dtype=float)
    scores = np.asarray([case.score for case in cases], dtype=float)
    d = np.sqrt(((np.asarray(candidates, dtype=float)[:, None, :] - genes[None, :, :]) ** 2).sum(axis=-1))
    nearest = d.argmin(axis=1)
    nearest_d = d[np.arange(len(d)), nearest]
    factor = np.ones(len(d)) if dmax <= 0.0 else np.maximum(0.0, (dmax - nearest_d) / dmax)
    out: np.ndarray = factor * scores[nearest]
    return out


class CaseBase(Sequence[Case]):
    """Cases in memory, saved to `path` (if given) after every change."""

    def __init__(self, dimensions: int, cases: Iterable[Case] = (), *, path: str | Path | None = None) -> None:
        self.dimensions = dimensions
        self.path = Path(path) if path is not None else None
        self._cases: list[Case] = list(cases)

    def __getitem__(self, index: int) -> Case:  # type: ignore[override]
        try:
            return self._cases[index]
        except IndexError:
            raise DesignError(f"no case {index} (the case base has {len(self._cases)})") from None

    def __len__(self) -> int:
        return len(self._cases)

    def __iter__(self) -> Iterator[Case]:
        return iter(self._cases)

    def add(self, genes: Sequence[float], score: float) -> int:
        g = self._check_genes(genes)
        self._cases.append(Case(g, check_score(score), time.time()))
        self._save()
        return len(self._cases) - 1

    def rescore(self, index: int, score: float) -> None:
        """The thesis' re-evaluation of a case."""
        case = self[index]
        self._cases[index] = Case(case.genes, check_score(score), case.added)
        self._save()

    def remove(self, index: int) -> None:
        self[index]
        del self._cases[index]
        self._save()

    def clear(self) -> None:
        self._cases.clear()
        self._save()

    def estimate(self, candidate: Sequence[float], dmax: float) -> float | None:
        return estimate_score(candidate, self._cases, dmax)

    def _check_genes(self, genes: Sequence[float]) -> tuple[float, ...]:
        values = tuple(float(v) for v in genes)
        if len(values) != self.dimensions or not all(math.isfinite(v) for v in values):
            raise DesignError(f"a case needs {self.dimensions} finite genes, got {list(genes)!r}")
        return values

    # --- persistence ------------------------------------------------------------------

    def to_json(self) -> str:
        body = {
            "schema": SCHEMA,
            "version": SCHEMA_VERSION,
            "dimensions": self.dimensions,
            "cases": [case.as_dict() for case in self._cases],
        }
        return json.dumps(body, indent=1) + "\n"

    def save(self, path: str | Path | None = None) -> None:
        target = Path(path) if path is not None else self.path
        if target is None:
            raise DesignError("this case base has no file to save to")
        write_atomic(target, self.to_json().encode("utf-8"))

    def _save(self) -> None:
        if self.path is not None:
            self.save()

    @classmethod
    def load(cls, path: str | Path, *, dimensions: int = 10, create: bool = True) -> CaseBase:
        """Open the case base at `path`; a missing file is an empty base if `create`. What
        killed writers left behind (`remove_stale_temps`) is removed first."""
        p = Path(path)
        remove_stale_temps(p)
        try:
            text = read_text(p, kind="case base")
        except FileNotFoundError:
            if create:
                return cls(dimensions, path=p)
            raise DesignError(f"{p}: no such case base file") from None
        return cls.from_json(text, source=str(p), dimensions=dimensions, path=p)

    @classmethod
    def from_json(cls, text: str, *, source: str, dimensions: int = 10, path: str | Path | None = None) -> CaseBase:
        data = read_document(text, source=source, schema=SCHEMA, version=SCHEMA_VERSION, kind="case base")
        dims = data.get("dimensions")
        if dims != dimensions:
            raise DesignError(f"{source}: case base has {dims!r} genes per case, expected {dimensions}")
        raw_cases = data.get("cases")
        if not isinstance(raw_cases, list):
            raise DesignError(f"{source}: field 'cases' must be a list")
        cases: list[Case] = []
        for number, raw in enumerate(raw_cases):
            where = f"{source}: case {number}"
            if not isinstance(raw, dict):
                raise DesignError(f"{where}: must be an object with 'genes' and 'score'")
            genes = raw.get("genes")
            if (
                not isinstance(genes, list)
                or len(genes) != dimensions
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in genes)
            ):
                raise DesignError(f"{where}: field 'genes' must be {dimensions} numbers, got {genes!r}")
            score = check_score(raw.get("score"), what=f"{where}: field 'score'")
            added = raw.get("added", 0.0)
            if not isinstance(added, (int, float)) or isinstance(added, bool):
                raise DesignError(f"{where}: field 'added' must be a time in seconds")
            cases.append(Case(tuple(float(v) for v in genes), score, float(added)))
        return cls(dimensions, cases, path=path)
