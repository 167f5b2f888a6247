"""`babi motion` and `babi send` end to end over a real pty to the emulator process."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import pytest

from tests.conftest import babi

OPEN = ["00002+", "00000+", "00002+", "00000+", "00002+", "00000+", "00010+", "00000+"]
OPEN_GAPS_S = [0.3, 1.0, 0.3, 1.0, 0.3, 1.0, 1.0]


def test_motion_open_code_by_code_and_gap_by_gap(emulator) -> None:
    result = babi("motion", "open", "--port", emulator.pty, check=True)
    assert result.stdout.split() == OPEN  # each code printed as it went out
    time.sleep(0.2)
    frames = emulator.frames()
    assert [f["code"] for f in frames] == OPEN
    gaps = [b["t"] - a["t"] for a, b in itertools.pairwise(frames)]
    assert gaps == pytest.approx(OPEN_GAPS_S, abs=0.01)
    assert frames[-1]["state"]["motors"] == dict.fromkeys(frames[-1]["state"]["motors"], "stop")
    assert frames[-1]["state"]["height_mm"] == pytest.approx(170, abs=3)


def test_motion_on_the_in_process_emulator_and_the_list() -> None:
    listing = babi("motion", "--list", check=True).stdout
    for name in ("open", "close", "come_on", "rotation", "dance", "sing"):
        assert name in listing
    result = babi("motion", "close", check=True)
    assert result.stdout.split() == ["00020+", "00001+", "00000+"]
    assert '"height_mm"' in result.stderr


def test_bad_motion_name_and_unreachable_port_fail_clearly(tmp_path: Path, emulator) -> None:
    bad = babi("motion", "fly", "--port", emulator.pty)
    assert bad.returncode == 1 and "no motion named 'fly'" in bad.stderr and "open" in bad.stderr
    gone = babi("motion", "open", "--port", str(tmp_path / "ttyUSB7"))
    assert gone.returncode == 1 and "no such device" in gone.stderr and "ttyUSB7" in gone.stderr
    assert "Traceback" not in bad.stderr + gone.stderr


def test_send_one_code_and_refuse_a_malformed_one(emulator) -> None:
    assert babi("send", "00002+", "--port", emulator.pty, check=True).stdout.strip() == "00002+"
    bad = babi("send", "00702+", "--port", emulator.pty)
    assert bad.returncode == 1 and "position 3" in bad.stderr and "right_wheel" in bad.stderr
    time.sleep(0.2)
    assert [f["code"] for f in emulator.frames()] == ["00002+"]  # the malformed code never reached the wire


def test_garbage_on_the_wire_is_counted_and_the_next_code_still_works(emulator) -> None:
    import serial

    with serial.Serial(emulator.pty, 9600, timeout=1) as port:
        port.write(b"xx00002+")
        port.write(b"hello+")
        port.write(b"01200+")
    time.sleep(0.3)
    records = emulator.records()
    assert [r.get("malformed") for r in records if "malformed" in r] == ["xx00002+", "hello+"]
    assert [r["code"] for r in records if "code" in r] == ["01200+"]
