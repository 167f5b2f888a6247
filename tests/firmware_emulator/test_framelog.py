"""The JSON-lines frame log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from babi.errors import ConfigError
from firmware_emulator.emulator import Emulator
from firmware_emulator.framelog import FrameLog, read_log


def test_one_line_per_frame_and_per_discarded_run_visible_at_once(tmp_path: Path) -> None:
    path = tmp_path / "frames.jsonl"
    log = FrameLog(path)
    emu = Emulator(log=log, start_time=50.0)
    emu.feed(b"00002+", 50.0)
    # Read while the log is still open: each line is already flushed.
    assert len(path.read_text().splitlines()) == 1
    emu.feed(b"\xffbad+\n", 50.3)
    emu.feed(b"00000+", 50.4)
    emu.advance(51.0)
    lines = path.read_text().splitlines()
    log.close()
    records = [json.loads(line) for line in lines]
    assert [r.get("code") or r.get("malformed") for r in records] == ["00002+", "\\xffbad+", "00000+"]
    assert [r["t"] for r in records] == pytest.approx([0.0, 0.3, 0.4])
    assert [r["mono"] for r in records] == pytest.approx([50.0, 50.3, 50.4])
    assert records[0]["state"]["motors"]["upper_joint"] == "forward"
    assert records[2]["state"]["upper_joint_deg"] == pytest.approx(40.0)  # 0.4 s at 100 deg/s
    assert "state" not in records[1]
    assert read_log(path) == records


def test_watchdog_stops_are_not_frame_log_lines(tmp_path: Path) -> None:
    path = tmp_path / "frames.jsonl"
    with FrameLog(path) as log:
        emu = Emulator(log=log, watchdog_s=0.5)
        emu.feed(b"00002+", 0.0)
        emu.advance(2.0)
    assert emu.watchdog_trips == [0.5]
    assert [r["code"] for r in read_log(path)] == ["00002+"]


def test_an_unwritable_log_path_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no-such-dir"):
        FrameLog(tmp_path / "no-such-dir" / "frames.jsonl")
