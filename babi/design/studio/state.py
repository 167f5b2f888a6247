"""What the studio pages operate: one design session per emotion, its case base, its log.

Thesis Fig. 48 is one form per design task; here a task is an emotion (or any design name),
each with its own `AutoSearch` over a `DesignSession`, a case base that persists in the work
directory (``cases/NAME.json``) and a session log per studio run (``sessions/NAME-TIME.jsonl``).
Requests arrive as JSON; every field is checked here and a bad one is a `DesignError` naming
it, so nothing half-applies.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

import platformdirs

from babi.design.autosearch import AutoSearch, SearchConfig
from babi.design.cases import CaseBase
from babi.design.genes import DIMENSIONS, GENES, Genes, motion_from_genes
from babi.design.session import Candidate, DesignSession, Slot
from babi.design.store import EMOTIONS, Design, DesignStore, design_name
from babi.design.wireframe import OPEN_POSE, design_pose, pose_frames
from babi.errors import BabiError, DesignError
from babi.motions import Motion, MotionLibrary

log = logging.getLogger(__name__)

MAX_SESSIONS = 16
FAST_FORWARD_MAX = 200


class StudioBody(Protocol):
    """The body a candidate's motion plays on: the daemon's, or an in-process emulator."""

    def is_open(self) -> bool:
        """True only in the open form: designed motions start from the open end stops."""
        ...

    async def play(self, motion: Motion) -> None:
        """Play `motion` to its end (an abort raises a `BabiError`)."""
        ...


def default_work_dir() -> Path:
    return platformdirs.user_data_path("babi", appauthor=False) / "design"


class Studio:
    def __init__(
        self,
        store: DesignStore,
        *,
        body: StudioBody | None = None,
        work_dir: str | Path | None = None,
        search: SearchConfig | None = None,
        seed: int | None = None,
        on_saved: Callable[[Design], None] | None = None,
    ) -> None:
        self.store = store
        self.body = body
        self.work_dir = Path(work_dir) if work_dir is not None else default_work_dir()
        self.search_config = search or SearchConfig()
        self.seed = seed
        self.on_saved = on_saved
        self.sessions: dict[str, AutoSearch] = {}
        self.revision = 0
        self._changed = asyncio.Event()
        self._playing: asyncio.Task[None] | None = None
        self.playing: str | None = None
        self.last_play_error: str | None = None
        self._forward_since: dict[str, int] = {}
        self._started = False
        self._library = MotionLibrary.builtin()

    # --- lifecycle ----------------------------------------------------------------------

    async def start(self) -> None:
        self._started = True
        for search in self.sessions.values():
            await search.start()

    async def aclose(self) -> None:
        self._started = False
        for search in self.sessions.values():
            await search.aclose()
        task, self._playing = self._playing, None
        if task is not None and not task.done():
            task.cancel()
            await asyncio.wait({task})

    async def wait_changed(self, revision: int) -> int:
        """Return once the revision is past `revision` (the page's event stream waits here)."""
        while self.revision <= revision:
            self._changed.clear()
            await self._changed.wait()
        return self.revision

    # --- sessions -----------------------------------------------------------------------

    async def session(self, name: str) -> AutoSearch:
        key = design_name(name)
        found = self.sessions.get(key)
        if found is not None:
            return found
        if len(self.sessions) >= MAX_SESSIONS:
            raise DesignError(f"the studio holds at most {MAX_SESSIONS} sessions; {key!r} would be one more")
        stamp = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
        cases = CaseBase.load(self.work_dir / "cases" / f"{key}.json", dimensions=DIMENSIONS)
        seed = None if self.seed is None else self.seed + len(self.sessions)
        session = DesignSession(
            seed=seed, cases=cases, log=self.work_dir / "sessions" / f"{key}-{stamp}.jsonl", name=key
        )
        search = AutoSearch(session, self.search_config)
        search.add_listener(lambda what: self._bump())
        self.sessions[key] = search
        if self._started:
            await search.start()
        self._bump()
        return search

    def _bump(self) -> None:
        self.revision += 1
        self._changed.set()

    # --- what the page shows ------------------------------------------------------------

    def snapshot(self, name: str) -> dict[str, Any]:
        key = design_name(name)
        search = self.sessions[key]
        s = search.session
        since = self._forward_since.get(key, 0)
        return {
            "revision": self.revision,
            "name": key,
            "emotions": list(EMOTIONS),
            "sessions": sorted(self.sessions),
            "generation": s.generation,
            "search": {
                "state": str(search.state),
                "generations": search.generations,
                "pace_s": search.config.pace_s,
                "resume_after_s": search.config.resume_after_s,
            },
            "pairs": [
                {
                    "pair": i,
                    "parent": _candidate(parent),
                    "child": _candidate(child) if child is not None else None,
                    "pick": search.picks.get(i),
                }
                for i, (parent, child) in enumerate(s.pairs())
            ],
            "cases": [
                {"index": i, "genes": [int(v) for v in c.genes], "score": c.score} for i, c in enumerate(s.cases)
            ],
            "suggestions": [x.as_dict() for x in search.suggestions(since=since)],
            "suggestions_since": since,
            "best": _candidate(s.best()),
            "genes": [{"key": g.key, "meaning": g.meaning} for g in GENES],
            "body": self.body_status(),
            "saved": self.store.names(),
        }

    def body_status(self) -> dict[str, Any]:
        if self.body is None:
            return {"available": False, "open": False, "playing": None, "error": None}
        try:
            is_open = bool(self.body.is_open())
        except BabiError as exc:
            return {"available": True, "open": False, "playing": self.playing, "error": str(exc)}
        return {"available": True, "open": is_open, "playing": self.playing, "error": self.last_play_error}

    @staticmethod
    def preview(genes: Genes) -> dict[str, Any]:
        """The candidate's motion as joint poses (the emulator's rates) and its own pose."""
        motion = motion_from_genes(genes)
        return {
            "genes": list(genes.values),
            "duration_ms": motion.duration_ms,
            "frames": [[round(t, 1), round(lo, 3), round(up, 3)] for t, lo, up in pose_frames(motion.timeline())],
            "open_pose": list(OPEN_POSE),
            "pose": list(design_pose(genes)),
        }

    # --- operations ---------------------------------------------------------------------

    async def operate(self, name: str, op: str, args: Mapping[str, Any]) -> dict[str, Any]:
        """Apply one operation of the person; a bad request changes nothing."""
        if not isinstance(args, Mapping):
            raise DesignError("the request body must be a JSON object")
        search = await self.session(name)
        key = search.session.name
        handler = _OPERATIONS.get(op)
        if handler is None:
            raise DesignError(f"unknown operation {op!r} (known: {', '.join(sorted(_OPERATIONS))})")
        result = await handler(self, search, args)
        self._bump()
        out = self.snapshot(key)
        if result is not None:
            out["result"] = result
        return out

    async def _fast_forward(self, search: AutoSearch, generations: int) -> int:
        self._forward_since[search.session.name] = search.generations
        return await search.fast_forward(generations)

    def _save(self, search: AutoSearch, genes: Genes, name: str, description: str) -> Design:
        design = Design(design_name(name), genes, description)
        path = self.store.save(design)
        saved = self.store.load(design.name)
        search.session.note("save", name=saved.name, genes=list(genes.values), path=str(path))
        if self.on_saved is not None:
            try:
                self.on_saved(saved)
            except Exception:
                log.exception("the saved-design hook failed for %s", saved.name)
        return saved

    async def _play(self, genes: Genes | None, motion_name: str | None) -> str:
        body = self.body
        if body is None:
            raise DesignError("no body to play on (this studio has none)")
        if self._playing is not None and not self._playing.done():
            raise DesignError(f"the body is busy playing {self.playing}")
        if motion_name is not None:
            motion = self._library[motion_name]
        else:
            assert genes is not None
            if not body.is_open():
                raise DesignError(
                    "the body is not open: a designed motion starts from the open form (open the body first)"
                )
            motion = motion_from_genes(genes, "candidate")
        self.playing = motion.name
        self.last_play_error = None
        self._playing = asyncio.create_task(self._run_play(body, motion), name="babi-studio-play")
        return motion.name

    async def _run_play(self, body: StudioBody, motion: Motion) -> None:
        try:
            await body.play(motion)
        except BabiError as exc:
            self.last_play_error = f"{motion.name}: {exc}"
            log.warning("studio: %s did not play: %s", motion.name, exc)
        finally:
            self.playing = None
            self._bump()

    async def wait_played(self) -> None:
        task = self._playing
        if task is not None:
            await asyncio.wait({task})


def _candidate(c: Candidate) -> dict[str, Any]:
    return {
        "pair": c.slot.pair,
        "side": c.slot.side,
        "genes": list(c.genes.values),
        "score": c.score,
        "estimate": c.estimate,
        "fitness": c.fitness,
    }


# --- request fields ---------------------------------------------------------------------


def _field(args: Mapping[str, Any], key: str) -> Any:
    if key not in args:
        raise DesignError(f"missing field {key!r}")
    return args[key]


def _int(args: Mapping[str, Any], key: str, low: int, high: int) -> int:
    value = _field(args, key)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise DesignError(f"field {key!r} must be a whole number {low}..{high}, got {value!r}")
    return value


def _score(args: Mapping[str, Any], key: str = "score", *, optional: bool = False) -> float | None:
    if optional and args.get(key) is None:
        return None
    value = _field(args, key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DesignError(f"field {key!r} must be a number from 0 to 10, got {value!r}")
    if not 0 <= value <= 10:
        raise DesignError(f"field {key!r} must be from 0 to 10, got {value!r}")
    return float(value)


def _slot(args: Mapping[str, Any]) -> Slot:
    pair = _int(args, "pair", 0, 1_000)
    side = _field(args, "side")
    if side not in ("parent", "child"):
        raise DesignError(f"field 'side' must be 'parent' or 'child', got {side!r}")
    return Slot(pair, side)


def _genes(args: Mapping[str, Any], key: str = "genes") -> Genes:
    value = _field(args, key)
    if not isinstance(value, list):
        raise DesignError(f"field {key!r} must be a list of {DIMENSIONS} whole numbers 0..10, got {value!r}")
    try:
        return Genes.of(value)
    except DesignError as exc:
        raise DesignError(f"field {key!r}: {exc}") from None


def _text(args: Mapping[str, Any], key: str, *, default: str = "", max_len: int = 200) -> str:
    value = args.get(key, default)
    if not isinstance(value, str) or len(value) > max_len:
        raise DesignError(f"field {key!r} must be text of at most {max_len} characters")
    return value


# --- the operations, by name ------------------------------------------------------------

Operation = Callable[[Studio, AutoSearch, Mapping[str, Any]], Any]


async def _op_evolve(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    s.evolve()


async def _op_pick(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    side = _field(args, "side")
    if side is not None and side not in ("parent", "child"):
        raise DesignError(f"field 'side' must be 'parent', 'child' or null, got {side!r}")
    s.pick(_int(args, "pair", 0, s.session.size - 1), side)


async def _op_select(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> list[list[str]]:
    return [[d.winner, d.reason] for d in s.select()]


async def _op_score(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    s.score(_slot(args), _score(args, optional=True))


async def _op_add_case(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> int:
    score = _score(args)
    assert score is not None
    if "genes" in args:
        return s.add_suggestion(_genes(args), score)
    return s.add_case(_slot(args), score)


async def _op_edit(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    s.edit(_slot(args), _genes(args), _score(args, optional=True))


async def _op_rescore_case(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    score = _score(args)
    assert score is not None
    s.rescore_case(_int(args, "index", 0, 1_000_000), score)


async def _op_remove_case(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    s.remove_case(_int(args, "index", 0, 1_000_000))


async def _op_reset(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    s.reset()


async def _op_search(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> None:
    on = _field(args, "on")
    if not isinstance(on, bool):
        raise DesignError(f"field 'on' must be true or false, got {on!r}")
    if on:
        s.start_search()
    else:
        s.stop_search()


async def _op_fast_forward(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> int:
    return await studio._fast_forward(s, _int(args, "generations", 1, FAST_FORWARD_MAX))


async def _op_save(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> dict[str, Any]:
    name = _text(args, "name", default=s.session.name, max_len=64) or s.session.name
    design = studio._save(s, _genes(args), name, _text(args, "description"))
    return {"name": design.name, "genes": list(design.genes.values)}


async def _op_play(studio: Studio, s: AutoSearch, args: Mapping[str, Any]) -> str:
    motion = args.get("motion")
    if motion is not None:
        if motion not in ("open", "close"):
            raise DesignError(f"field 'motion' must be 'open' or 'close', got {motion!r}")
        return await studio._play(None, motion)
    return await studio._play(_genes(args), None)


_OPERATIONS: dict[str, Operation] = {
    "evolve": _op_evolve,
    "pick": _op_pick,
    "select": _op_select,
    "score": _op_score,
    "add_case": _op_add_case,
    "edit": _op_edit,
    "rescore_case": _op_rescore_case,
    "remove_case": _op_remove_case,
    "reset": _op_reset,
    "search": _op_search,
    "fast_forward": _op_fast_forward,
    "save": _op_save,
    "play": _op_play,
}
