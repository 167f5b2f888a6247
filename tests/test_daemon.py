"""End to end: the daemon as a subprocess, the emulator on a real pty, `babi say` as a user runs it."""

from __future__ import annotations

import itertools
import json
import signal
import socket as socketlib
import stat
import time
from pathlib import Path

import pytest

from tests.conftest import babi

OPEN = ["00002+", "00000+", "00002+", "00000+", "00002+", "00000+", "00010+", "00000+"]


def test_say_open_answers_and_the_emulator_log_holds_the_open_sequence(emulator, daemon_factory) -> None:
    daemon = daemon_factory("--port", emulator.pty)
    result = daemon.say("open")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "Hello, I am BaBi."
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and len(emulator.frames()) < 9:
        time.sleep(0.1)
    codes = [f["code"] for f in emulator.frames()]
    # The link supervisor's stop comes first, then the thesis' open sequence (Fig. 35).
    assert codes[0] == "00000+"
    assert codes[1:9] == OPEN, codes
    frames = emulator.frames()[1:9]
    gaps = [round(b["t"] - a["t"], 2) for a, b in itertools.pairwise(frames)]
    assert gaps == pytest.approx([0.3, 1.0, 0.3, 1.0, 0.3, 1.0, 1.0], abs=0.03)
    assert frames[-1]["state"]["height_mm"] == pytest.approx(170, abs=3)


def test_say_json_has_intent_reply_and_motion(emulator, daemon_factory) -> None:
    daemon = daemon_factory("--port", emulator.pty)
    reply = json.loads(daemon.say("Dance please!", "--json").stdout)
    assert reply["ok"] and reply["intent"] == "command" and reply["reply"] == "Okay!" and reply["motion"] == "dance"
    chat = json.loads(daemon.say("Can I chat with you?", "--json").stdout)
    assert chat["intent"] == "chat" and chat["reply"] == "Of course you can!" and chat["motion"] is None


def test_stop_mid_dance_stops_the_motors_within_100_ms(emulator, daemon_factory) -> None:
    daemon = daemon_factory("--port", emulator.pty)
    assert daemon.say("dance").returncode == 0
    time.sleep(1.2)
    t_stop = time.monotonic()  # measured from the request on the socket, not from CLI start-up
    [reply] = _raw(daemon.socket, b'{"type": "say", "text": "stop"}\n')
    assert reply["ok"] and reply["command"] == "stop"
    time.sleep(0.3)
    frames = emulator.frames()
    last = frames[-1]
    assert last["code"] == "00000+"
    assert last["state"]["motors"] == dict.fromkeys(last["state"]["motors"], "stop")
    # `mono` is the emulator's monotonic clock, the same clock as ours.
    assert last["mono"] - t_stop < 0.1
    assert any(f["code"] != "00000+" for f in frames)  # it was dancing


def test_no_daemon_says_so_and_how_to_start_one(tmp_path: Path) -> None:
    result = babi("say", "open", "--socket", str(tmp_path / "none.sock"))
    assert result.returncode != 0
    assert "no babi daemon is listening" in result.stderr and "babi run" in result.stderr


def test_socket_is_private_and_removed_on_sigterm(daemon_factory) -> None:
    daemon = daemon_factory()
    mode = stat.S_IMODE(daemon.socket.stat().st_mode)
    assert mode == 0o600
    log = daemon.stop()
    assert daemon.proc.returncode == 128 + signal.SIGTERM, log
    assert not daemon.socket.exists()


def test_bad_config_exits_non_zero_naming_the_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[daemon]\nlanguages = ["en"]\n\n[motion]\nkeepalive_s = "often"\n')
    result = babi("run", "--config", str(bad), "--socket", str(tmp_path / "s.sock"))
    assert result.returncode != 0
    assert "motion.keepalive_s" in result.stderr and f"{bad}:5" in result.stderr
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[chat]\nbakend = 'openai'\n")
    result = babi("run", "--config", str(unknown), "--socket", str(tmp_path / "s.sock"))
    assert result.returncode != 0 and "chat.bakend: unknown key" in result.stderr


def _raw(sock_path: Path, data: bytes, *, shut: bool = False) -> list[dict]:
    with socketlib.socket(socketlib.AF_UNIX, socketlib.SOCK_STREAM) as s:
        s.settimeout(5)
        s.connect(str(sock_path))
        s.sendall(data)
        if shut:
            s.shutdown(socketlib.SHUT_WR)
        chunks = b""
        while True:
            try:
                chunk = s.recv(65536)
            except TimeoutError:
                break
            if not chunk:
                break
            chunks += chunk
            if not shut and chunks.endswith(b"\n") and chunks.count(b"\n") >= data.count(b"\n"):
                break
    return [json.loads(line) for line in chunks.splitlines() if line.strip()]


def test_garbage_oversized_and_half_requests_get_errors_and_the_daemon_lives(daemon_factory) -> None:
    daemon = daemon_factory()
    [r] = _raw(daemon.socket, b"this is not json\n")
    assert r["ok"] is False and "not a JSON request" in r["error"]
    [r] = _raw(daemon.socket, b'{"type": "fly"}\n')
    assert r["ok"] is False and "unknown request type 'fly'" in r["error"]
    [r] = _raw(daemon.socket, b"[1, 2]\n")
    assert r["ok"] is False and "JSON object" in r["error"]
    [r] = _raw(daemon.socket, b'{"type": "say"}\n')
    assert r["ok"] is False and "'text'" in r["error"]
    [r] = _raw(daemon.socket, b"\xff\xfe\x00garbage\n")
    assert r["ok"] is False
    [r] = _raw(daemon.socket, b'{"type": "say", "text": "' + b"a" * (70 * 1024) + b'"}\n', shut=True)
    assert r["ok"] is False and "too large" in r["error"]
    [r] = _raw(daemon.socket, b'{"type": "say", "te', shut=True)
    assert r["ok"] is False and "incomplete request" in r["error"]
    two = _raw(daemon.socket, b'{"type": "status"}\n{"type": "motion", "name": "fly"}\n')
    assert two[0]["ok"] is True and two[1]["ok"] is False and "no motion named 'fly'" in two[1]["error"]
    assert daemon.proc.poll() is None
    assert daemon.say("open").stdout.strip() == "Hello, I am BaBi."


def test_an_answer_with_an_emotion_shows_that_face_and_plays_its_motion(
    emulator, daemon_factory, tmp_path: Path
) -> None:
    face = tmp_path / "face.svg"
    daemon = daemon_factory("--port", emulator.pty, config=f'[face]\noutput = "{face}"\nplay_motion = true\n')
    closed = json.loads(daemon.say("Are you happy?", "--json").stdout)
    assert closed["emotion"] == "pleasure" and closed["motion"] is None  # a closed body does not emote
    assert daemon.say("open").returncode == 0
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        status = json.loads(babi("status", "--json", "--socket", str(daemon.socket)).stdout)
        if status["body"]["form"] == "open" and status["body"]["motion"] is None:
            break
        time.sleep(0.1)
    assert status["body"]["form"] == "open"
    reply = json.loads(daemon.say("Are you happy?", "--json").stdout)
    assert reply["reply"] == "I am very happy to meet you."
    assert reply["emotion"] == "pleasure" and reply["motion"] == "emotion_pleasure"
    sad = json.loads(daemon.say("What is the capital of Atlantis?", "--json").stdout)
    assert sad["emotion"] == "sadness"  # "I don't know" is a sad answer
    # Played only if the happy motion had ended: an emotion never cuts a motion off.
    assert sad["motion"] in (None, "emotion_sadness")
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        status = json.loads(babi("status", "--json", "--socket", str(daemon.socket)).stdout)
        if status["face"]["emotion"] == "sadness":
            break
        time.sleep(0.1)
    assert status["face"]["emotion"] == "sadness"
    assert face.read_text().lstrip().startswith("<svg") or "<svg" in face.read_text()[:200]
    joints = [f for f in emulator.frames() if f["code"] != "00000+"]
    assert joints and all(f["code"][1:3] == "00" for f in joints)  # joint motions (open, emotions), no wheels


def test_sigterm_mid_dance_stops_the_motors(emulator, daemon_factory) -> None:
    daemon = daemon_factory("--port", emulator.pty)
    assert daemon.say("dance").returncode == 0
    time.sleep(0.8)
    daemon.stop()
    assert daemon.proc.returncode == 128 + signal.SIGTERM
    time.sleep(0.2)
    assert emulator.frames()[-1]["code"] == "00000+"


def test_emulator_log_of_the_in_process_body(tmp_path: Path, daemon_factory) -> None:
    log = tmp_path / "inproc.jsonl"
    daemon = daemon_factory("--emulator-log", str(log))
    assert daemon.say("close").returncode == 0
    time.sleep(2.3)
    daemon.stop()
    records = [json.loads(line) for line in log.read_text().splitlines()]
    codes = [r["code"] for r in records if "code" in r]
    assert codes == ["00000+", "00020+", "00001+", "00000+"]
    assert all({"t", "mono", "state"} <= set(r) for r in records if "code" in r)
    assert {"x_m", "y_m", "heading_deg", "lower_joint_deg", "upper_joint_deg", "camera_lift", "motors"} <= set(
        records[-1]["state"]
    )
