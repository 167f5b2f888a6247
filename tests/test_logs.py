"""Log lines for a terminal and for journald, and floods held back."""

from __future__ import annotations

import io
import logging
import os
from pathlib import Path

from babi.logs import JournalFormatter, RepeatFilter, is_journal_stream, setup_logging, syslog_priority


def record(msg: str, level: int = logging.WARNING, *args: object, name: str = "babi.x") -> logging.LogRecord:
    return logging.LogRecord(name, level, __file__, 1, msg, args, None)


def test_journal_lines_carry_the_syslog_priority_on_every_line() -> None:
    formatter = JournalFormatter()
    try:
        raise ValueError("boom")
    except ValueError:
        import sys

        rec = logging.LogRecord("babi.daemon", logging.ERROR, __file__, 1, "failed %s", ("x",), sys.exc_info())
    lines = formatter.format(rec).splitlines()
    assert lines[0] == "<3>babi.daemon: failed x"
    assert len(lines) > 2 and all(line.startswith("<3>") for line in lines)
    assert [syslog_priority(level) for level in (10, 20, 30, 40, 50)] == [7, 6, 4, 3, 2]


def test_journal_stream_must_be_our_stderr(tmp_path: Path) -> None:
    with open(tmp_path / "log", "w") as stream:
        st = os.fstat(stream.fileno())
        assert is_journal_stream(stream, {"JOURNAL_STREAM": f"{st.st_dev}:{st.st_ino}"})
        assert not is_journal_stream(stream, {"JOURNAL_STREAM": f"{st.st_dev}:{st.st_ino + 1}"})
        assert not is_journal_stream(stream, {})
        assert not is_journal_stream(io.StringIO(), {"JOURNAL_STREAM": "1:2"})


def test_setup_logging_writes_journal_lines_without_a_timestamp_under_systemd(tmp_path: Path) -> None:
    root = logging.getLogger()
    saved = (root.handlers[:], root.level)
    with open(tmp_path / "log", "w") as stream:
        st = os.fstat(stream.fileno())
        handler = setup_logging(logging.INFO, stream=stream, env={"JOURNAL_STREAM": f"{st.st_dev}:{st.st_ino}"})
        try:
            logging.getLogger("babi.test").warning("watch %s", "out")
            logging.getLogger("babi.test").info("fine")
        finally:
            root.removeHandler(handler)
            root.handlers[:], root.level = saved
    assert (tmp_path / "log").read_text().splitlines() == ["<4>babi.test: watch out", "<6>babi.test: fine"]


def test_a_flood_of_one_message_is_muted_and_counted() -> None:
    now = [0.0]
    flood = RepeatFilter(burst=3, template_burst=20, window_s=10, clock=lambda: now[0])
    passed = [flood.filter(record("cannot accept %s", logging.WARNING, "EMFILE")) for _ in range(1000)]
    assert sum(passed) == 4  # three, then one that says the rest are muted
    assert flood.muted_total == 996
    other = record("another message")
    assert flood.filter(other)
    now[0] = 11.0
    after = record("cannot accept %s", logging.WARNING, "EMFILE")
    assert flood.filter(after) and "996 more like this" in after.getMessage()


def test_distinct_lines_of_one_template_pass_up_to_a_larger_bound() -> None:
    flood = RepeatFilter(burst=3, template_burst=20, window_s=10, clock=lambda: 0.0)
    plugins = [flood.filter(record("plugin %s loaded", logging.INFO, f"p{i}")) for i in range(12)]
    assert all(plugins)  # a dozen plugins at start-up are a dozen lines, not a flood
    numbered = [flood.filter(record("client %d failed", logging.WARNING, i)) for i in range(1000)]
    assert sum(numbered) == 21
