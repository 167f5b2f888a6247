"""The agenda: reminders, timers, alarms and schedule entries, in SQLite, losing nothing.

One file, ``agenda.sqlite3`` in the state directory, in WAL mode with ``synchronous =
FULL``: an item is acknowledged ("Okay, I will remind you ...") only after its
transaction is on disk, so neither a kill -9 nor a power cut loses it (tests/secretary
kills a writer 100 times mid-write). The schema carries its version in ``PRAGMA
user_version``; a file from a newer babi is refused with a clear error rather than
guessed at, an older one is migrated in one transaction.

`Agenda` is synchronous (the CLI uses it as it is, importing nothing else);
`AsyncAgenda` runs the same methods on one worker thread for the daemon, so the event
loop never waits on the disk. Several processes may use the file at once (the daemon,
`babi reminders cancel`): an item fires only if one ``UPDATE ... WHERE state =
'pending'`` claims it, so a cancelled item never fires and none fires twice.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal, ParamSpec, TypeVar

from babi.errors import BabiError

__all__ = ["KINDS", "SCHEMA_VERSION", "Agenda", "AgendaError", "AsyncAgenda", "Item", "agenda_path"]

Kind = Literal["reminder", "timer", "alarm", "event"]
KINDS: tuple[str, ...] = ("reminder", "timer", "alarm", "event")
STATES = ("pending", "done", "cancelled")
SCHEMA_VERSION = 2
FILENAME = "agenda.sqlite3"

_SCHEMA = [
    # version 1
    """
    CREATE TABLE items (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        kind TEXT NOT NULL CHECK (kind IN ('reminder', 'timer', 'alarm', 'event')),
        text TEXT NOT NULL,
        due REAL NOT NULL,
        language TEXT NOT NULL DEFAULT 'en',
        state TEXT NOT NULL DEFAULT 'pending' CHECK (state IN ('pending', 'done', 'cancelled')),
        created REAL NOT NULL,
        fired REAL,
        late INTEGER NOT NULL DEFAULT 0
    );
    CREATE INDEX items_pending_due ON items (state, due);
    CREATE INDEX items_due ON items (due);
    """,
    # version 2: a trigram index of the texts, so "cancel the reminder to call mom" finds
    # its items without reading every pending one (substring match, as instr does).
    """
    CREATE VIRTUAL TABLE items_text USING fts5(text, content='items', content_rowid='id', tokenize='trigram');
    INSERT INTO items_text (items_text) VALUES ('rebuild');
    CREATE TRIGGER items_text_insert AFTER INSERT ON items BEGIN
        INSERT INTO items_text (rowid, text) VALUES (new.id, new.text);
    END;
    CREATE TRIGGER items_text_delete AFTER DELETE ON items BEGIN
        INSERT INTO items_text (items_text, rowid, text) VALUES ('delete', old.id, old.text);
    END;
    CREATE TRIGGER items_text_update AFTER UPDATE OF text ON items BEGIN
        INSERT INTO items_text (items_text, rowid, text) VALUES ('delete', old.id, old.text);
        INSERT INTO items_text (rowid, text) VALUES (new.id, new.text);
    END;
    """,
]
_TRIGRAM = 3
"""The trigram index finds words of three characters or more; shorter ones are checked row by row."""


def _statements(script: str) -> Iterator[str]:
    """The statements of `script` one by one (a trigger's body holds semicolons of its own)."""
    statement = ""
    for part in script.split(";"):
        statement += part + ";"
        if sqlite3.complete_statement(statement):
            if statement.strip(" \n;"):
                yield statement.strip()
            statement = ""


class AgendaError(BabiError):
    """The agenda file cannot be opened, is from a newer babi, or a request is wrong."""


def agenda_path(state_dir: Path) -> Path:
    return state_dir / FILENAME


@dataclass(frozen=True, slots=True)
class Item:
    id: int
    kind: str
    text: str
    due: float
    """Unix time (seconds, UTC)."""
    language: str
    state: str
    created: float
    fired: float | None = None
    late: bool = False
    """Fired after the daemon came back: it was due while babi was not running."""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _item(row: sqlite3.Row) -> Item:
    return Item(
        id=row["id"],
        kind=row["kind"],
        text=row["text"],
        due=row["due"],
        language=row["language"],
        state=row["state"],
        created=row["created"],
        fired=row["fired"],
        late=bool(row["late"]),
    )


class Agenda:
    """The store, for one thread. Use as a context manager, or call `close`."""

    def __init__(self, path: Path, *, clock: Callable[[], float] = time.time, busy_timeout_s: float = 5.0) -> None:
        self.path = Path(path)
        self.clock = clock
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.db = sqlite3.connect(self.path, timeout=busy_timeout_s, isolation_level=None)
        except (OSError, sqlite3.Error) as exc:
            raise AgendaError(f"cannot open the agenda {self.path}: {exc}") from exc
        self.db.row_factory = sqlite3.Row
        try:
            self.db.execute("PRAGMA journal_mode = WAL")
            self.db.execute("PRAGMA synchronous = FULL")
            self.db.execute("PRAGMA foreign_keys = ON")
            self._migrate()
        except sqlite3.DatabaseError as exc:
            self.db.close()
            raise AgendaError(f"the agenda {self.path} is not a usable SQLite database: {exc}") from exc

    def __enter__(self) -> Agenda:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.db.close()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield self.db
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        self.db.execute("COMMIT")

    def _migrate(self) -> None:
        version = self.db.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise AgendaError(
                f"the agenda {self.path} has schema version {version}, newer than this babi knows "
                f"({SCHEMA_VERSION}); upgrade babi or move the file away"
            )
        if version == SCHEMA_VERSION:
            return
        with self._transaction() as db:
            for step in _SCHEMA[version:]:
                for statement in _statements(step):
                    db.execute(statement)
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    @property
    def schema_version(self) -> int:
        return int(self.db.execute("PRAGMA user_version").fetchone()[0])

    # --- writes -------------------------------------------------------------------

    def add(self, kind: str, text: str, due: float, *, language: str = "en") -> Item:
        """Store an item; when this returns, it is on disk."""
        if kind not in KINDS:
            raise AgendaError(f"unknown agenda kind {kind!r} (one of {', '.join(KINDS)})")
        text = text.strip()
        if not text:
            raise AgendaError("an agenda item needs a text")
        if len(text) > 500:
            raise AgendaError(f"an agenda item's text is at most 500 characters, got {len(text)}")
        now = self.clock()
        with self._transaction() as db:
            cursor = db.execute(
                "INSERT INTO items (kind, text, due, language, created) VALUES (?, ?, ?, ?, ?)",
                (kind, text, float(due), language, now),
            )
            row = db.execute("SELECT * FROM items WHERE id = ?", (cursor.lastrowid,)).fetchone()
        return _item(row)

    def cancel(self, item_id: int) -> Item:
        with self._transaction() as db:
            row = db.execute("SELECT * FROM items WHERE id = ?", (item_id,)).fetchone()
            if row is None:
                raise AgendaError(f"there is no agenda item {item_id}")
            if row["state"] != "pending":
                raise AgendaError(f"agenda item {item_id} is already {row['state']}")
            db.execute("UPDATE items SET state = 'cancelled' WHERE id = ?", (item_id,))
        return _item(row)

    def claim(self, item_id: int, *, late: bool = False) -> bool:
        """Mark a due item fired; False when it is no longer pending (cancelled, or fired
        by another process): the caller then does not announce it."""
        with self._transaction() as db:
            cursor = db.execute(
                "UPDATE items SET state = 'done', fired = ?, late = ? WHERE id = ? AND state = 'pending'",
                (self.clock(), int(late), item_id),
            )
        return cursor.rowcount == 1

    # --- reads --------------------------------------------------------------------

    def get(self, item_id: int) -> Item | None:
        row = self.db.execute("SELECT * FROM items WHERE id = ?", (item_id,)).fetchone()
        return _item(row) if row else None

    def pending(self, *, kind: str | None = None, limit: int = 1000) -> list[Item]:
        if kind is None:
            rows = self.db.execute(
                "SELECT * FROM items WHERE state = 'pending' ORDER BY due, id LIMIT ?", (limit,)
            ).fetchall()
        else:
            rows = self.db.execute(
                "SELECT * FROM items WHERE state = 'pending' AND kind = ? ORDER BY due, id LIMIT ?", (kind, limit)
            ).fetchall()
        return [_item(r) for r in rows]

    def find(self, *, kind: str | None = None, words: tuple[str, ...] = (), limit: int = 1000) -> list[Item]:
        """Pending items of `kind` whose text holds every one of `words` (case-folded)."""
        indexed = [w for w in words if len(w) >= _TRIGRAM]
        params: list[Any] = []
        if indexed:
            query = (
                "SELECT * FROM items WHERE id IN (SELECT rowid FROM items_text WHERE items_text MATCH ?) "
                "AND state = 'pending'"
            )
            params.append(" AND ".join('"' + w.replace('"', '""') + '"' for w in indexed))
        else:
            query = "SELECT * FROM items WHERE state = 'pending'"
        if kind is not None:
            query += " AND kind = ?"
            params.append(kind)
        for word in words:
            query += " AND instr(lower(text), ?) > 0"
            params.append(word.casefold())
        rows = self.db.execute(query + " ORDER BY due, id LIMIT ?", (*params, limit)).fetchall()
        return [_item(r) for r in rows]

    def between(self, start: float, end: float, *, limit: int = 100) -> list[Item]:
        """Pending items due in [start, end): a day's schedule."""
        rows = self.db.execute(
            "SELECT * FROM items WHERE state = 'pending' AND due >= ? AND due < ? ORDER BY due, id LIMIT ?",
            (start, end, limit),
        ).fetchall()
        return [_item(r) for r in rows]

    def next_due(self) -> Item | None:
        row = self.db.execute("SELECT * FROM items WHERE state = 'pending' ORDER BY due, id LIMIT 1").fetchone()
        return _item(row) if row else None

    def overdue(self, now: float, *, limit: int = 1000) -> list[Item]:
        rows = self.db.execute(
            "SELECT * FROM items WHERE state = 'pending' AND due <= ? ORDER BY due, id LIMIT ?", (now, limit)
        ).fetchall()
        return [_item(r) for r in rows]

    def count(self, *, state: str = "pending") -> int:
        return int(self.db.execute("SELECT count(*) FROM items WHERE state = ?", (state,)).fetchone()[0])

    def all(self, *, limit: int = 10000) -> list[Item]:
        rows = self.db.execute("SELECT * FROM items ORDER BY id LIMIT ?", (limit,)).fetchall()
        return [_item(r) for r in rows]

    def integrity(self) -> str:
        return str(self.db.execute("PRAGMA integrity_check").fetchone()[0])


P = ParamSpec("P")
R = TypeVar("R")


class AsyncAgenda:
    """`Agenda` on one worker thread: every call is ordered and off the event loop."""

    def __init__(self, path: Path, *, clock: Callable[[], float] = time.time) -> None:
        self.path = path
        self._clock = clock
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="babi-agenda")
        self._agenda: Agenda | None = None

    async def open(self) -> AsyncAgenda:
        self._agenda = await self._run(Agenda, self.path, clock=self._clock)
        return self

    async def close(self) -> None:
        agenda, self._agenda = self._agenda, None
        if agenda is not None:
            await self._run(agenda.close)
        self._executor.shutdown(wait=True)

    async def _run(self, fn: Callable[P, R], *args: P.args, **kwargs: P.kwargs) -> R:
        import asyncio  # here, so that `babi reminders` does not pay for it

        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._executor, lambda: fn(*args, **kwargs))

    @property
    def agenda(self) -> Agenda:
        if self._agenda is None:
            raise AgendaError("the agenda is not open")
        return self._agenda

    async def add(self, kind: str, text: str, due: float, *, language: str = "en") -> Item:
        return await self._run(self.agenda.add, kind, text, due, language=language)

    async def cancel(self, item_id: int) -> Item:
        return await self._run(self.agenda.cancel, item_id)

    async def claim(self, item_id: int, *, late: bool = False) -> bool:
        return await self._run(self.agenda.claim, item_id, late=late)

    async def pending(self, *, kind: str | None = None, limit: int = 1000) -> list[Item]:
        return await self._run(self.agenda.pending, kind=kind, limit=limit)

    async def get(self, item_id: int) -> Item | None:
        return await self._run(self.agenda.get, item_id)

    async def find(self, *, kind: str | None = None, words: tuple[str, ...] = (), limit: int = 1000) -> list[Item]:
        return await self._run(self.agenda.find, kind=kind, words=words, limit=limit)

    async def between(self, start: float, end: float, *, limit: int = 100) -> list[Item]:
        return await self._run(self.agenda.between, start, end, limit=limit)

    async def next_due(self) -> Item | None:
        return await self._run(self.agenda.next_due)

    async def overdue(self, now: float, *, limit: int = 1000) -> list[Item]:
        return await self._run(self.agenda.overdue, now, limit=limit)

    async def count(self, *, state: str = "pending") -> int:
        return await self._run(self.agenda.count, state=state)
