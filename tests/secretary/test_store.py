"""The agenda store: what was acknowledged is there after anything, kill -9 included."""

from __future__ import annotations

import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from babi.secretary.store import _SCHEMA, SCHEMA_VERSION, Agenda, AgendaError, AsyncAgenda, _statements

REPO = Path(__file__).resolve().parents[2]


def test_add_claim_cancel_and_queries(tmp_path: Path) -> None:
    with Agenda(tmp_path / "a.sqlite3", clock=lambda: 1000.0) as agenda:
        a = agenda.add("reminder", "call mom", 2000.0)
        b = agenda.add("timer", "3 minutes", 1500.0, language="zh")
        c = agenda.add("event", "dentist", 90000.0)
        assert agenda.schema_version == SCHEMA_VERSION
        assert [i.id for i in agenda.pending()] == [b.id, a.id, c.id]
        assert agenda.next_due() == b
        assert [i.id for i in agenda.between(1000.0, 86400.0)] == [b.id, a.id]
        assert agenda.overdue(1600.0) == [b]
        assert agenda.claim(b.id) is True
        assert agenda.claim(b.id) is False  # never fires twice
        assert agenda.cancel(a.id).id == a.id
        assert agenda.claim(a.id) is False  # a cancelled item never fires
        with pytest.raises(AgendaError, match="already cancelled"):
            agenda.cancel(a.id)
        with pytest.raises(AgendaError, match="no agenda item 99"):
            agenda.cancel(99)
        assert [i.id for i in agenda.pending()] == [c.id]
        assert agenda.get(b.id).state == "done" and agenda.get(b.id).fired == 1000.0


@pytest.mark.parametrize(
    ("kind", "text", "message"),
    [
        ("nap", "x", "unknown agenda kind 'nap'"),
        ("reminder", "  ", "needs a text"),
        ("reminder", "x" * 501, "at most 500"),
    ],
)
def test_bad_items_are_refused_and_nothing_is_stored(tmp_path: Path, kind: str, text: str, message: str) -> None:
    with Agenda(tmp_path / "a.sqlite3") as agenda:
        with pytest.raises(AgendaError, match=message):
            agenda.add(kind, text, 1.0)
        assert agenda.count() == 0


def test_a_newer_schema_is_refused_and_garbage_is_named(tmp_path: Path) -> None:
    path = tmp_path / "a.sqlite3"
    Agenda(path).close()
    db = sqlite3.connect(path)
    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    db.commit()
    db.close()
    with pytest.raises(AgendaError, match="newer than this babi knows"):
        Agenda(path)
    junk = tmp_path / "junk.sqlite3"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(AgendaError, match="not a usable SQLite database"):
        Agenda(junk)
    assert junk.read_bytes().startswith(b"this is not a database")  # left as it was


def test_wal_mode_and_full_sync(tmp_path: Path) -> None:
    with Agenda(tmp_path / "a.sqlite3") as agenda:
        assert agenda.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert agenda.db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL


async def test_the_async_agenda_runs_the_same_store(tmp_path: Path) -> None:
    agenda = await AsyncAgenda(tmp_path / "a.sqlite3").open()
    try:
        item = await agenda.add("alarm", "7:00 AM", time.time() + 60)
        assert (await agenda.next_due()) == item
        assert await agenda.count() == 1
    finally:
        await agenda.close()


WRITER = """
import sys, time
from babi.secretary.store import Agenda
agenda = Agenda(sys.argv[1])
n = int(sys.argv[2])
while True:
    item = agenda.add("reminder", f"item {n}", time.time() + 3600)
    print(item.id, flush=True)   # acknowledged: add() returned, the transaction is on disk
    n += 1
"""


def test_100_kills_during_writes_lose_no_acknowledged_item(tmp_path: Path) -> None:
    path = tmp_path / "agenda.sqlite3"
    Agenda(path).close()
    acknowledged: set[int] = set()
    rng = random.Random(14)
    for kill in range(100):
        proc = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path), str(kill * 100000)],
            stdout=subprocess.PIPE,
            text=True,
            cwd=REPO,
        )
        assert proc.stdout is not None
        first = proc.stdout.readline()  # it is writing
        assert first.strip().isdigit(), first
        acknowledged.add(int(first))
        time.sleep(rng.uniform(0.0, 0.03))
        os.kill(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate(timeout=10)
        acknowledged.update(int(line) for line in out.split() if line.isdigit())
        assert proc.returncode == -signal.SIGKILL
    with Agenda(path) as agenda:
        assert agenda.integrity() == "ok"
        stored = {item.id for item in agenda.all(limit=10**7)}
    assert len(acknowledged) > 100
    assert acknowledged <= stored, f"lost: {sorted(acknowledged - stored)[:10]}"


def test_a_version_1_agenda_is_migrated_with_its_items_found_by_text(tmp_path: Path) -> None:
    path = tmp_path / "v1.sqlite3"
    db = sqlite3.connect(path)
    for statement in _statements(_SCHEMA[0]):
        db.execute(statement)
    db.execute(
        "INSERT INTO items (kind, text, due, created) VALUES ('reminder', 'call Mom about the party', 100, 1),"
        " ('timer', 'tea', 200, 1)"
    )
    db.execute("PRAGMA user_version = 1")
    db.commit()
    db.close()
    with Agenda(path) as agenda:
        assert agenda.schema_version == SCHEMA_VERSION
        assert [i.text for i in agenda.find(words=("mom", "party"))] == ["call Mom about the party"]
        assert [i.text for i in agenda.find(kind="timer", words=("tea",))] == ["tea"]
        added = agenda.add("reminder", "water the plants", 300)
        assert agenda.find(words=("plants",)) == [added]
        agenda.cancel(added.id)
        assert agenda.find(words=("plants",)) == []


_TEXT = st.text(alphabet="abcABC mo提醒妈", max_size=12)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(texts=st.lists(_TEXT.filter(str.strip), min_size=1, max_size=8), words=st.lists(_TEXT, max_size=3))
def test_find_by_the_index_equals_a_scan_of_every_text(tmp_path: Path, texts: list[str], words: list[str]) -> None:
    path = tmp_path / f"a-{uuid.uuid4().hex}.sqlite3"
    with Agenda(path) as agenda:
        items = [agenda.add("reminder", text, i) for i, text in enumerate(texts)]
        wanted = tuple(w.strip().casefold() for w in words if w.strip())
        scanned = [i for i in items if all(w in i.text.lower() for w in wanted)]
        assert agenda.find(words=wanted) == scanned
