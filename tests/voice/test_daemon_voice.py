"""Voice end to end: WAV -> the running daemon's VAD and vosk -> intent -> the emulator on a pty."""

from __future__ import annotations

import json
import time
import wave
from pathlib import Path

import pytest

from babi.voice.capture.source import SAMPLE_RATE
from tests.conftest import babi

from .support import clip, needs_espeak, needs_model

pytestmark = [needs_model, needs_espeak]


def write_wav(path: Path, *pcms: bytes) -> Path:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(SAMPLE_RATE)
        for pcm in pcms:
            w.writeframes(pcm)
    return path


def listen(daemon, path: Path, *extra: str) -> list[dict]:
    result = babi("listen", str(path), "--json", "--socket", str(daemon.socket), *extra, timeout=120)
    assert result.returncode == 0, result.stderr
    return [json.loads(line) for line in result.stdout.splitlines()]


@pytest.mark.parametrize("snr_db", [None, 10.0])
def test_spoken_open_opens_the_body_and_chat_moves_nothing(emulator, daemon_factory, tmp_path: Path, snr_db) -> None:
    daemon = daemon_factory("--port", emulator.pty)
    # Half duplex: what the mic hears while BaBi answers is ignored, so leave it time to talk.
    pause = b"\x00\x00" * int(SAMPLE_RATE * 2.5)
    wav = write_wav(
        tmp_path / "talk.wav",
        clip("open", snr_db=snr_db).pcm,
        pause,
        clip("what is your name", snr_db=snr_db, seed=1).pcm,
    )
    records = listen(daemon, wav)
    assert [r["extra"]["intent"] for r in records] == ["command", "chat"]
    opened, chat = records
    assert opened["extra"]["reply"] == "Hello, I am BaBi." and opened["extra"]["motion"] == "open"
    timings = opened["extra"]["timings_ms"]
    assert 0 < timings["final_text"] <= timings["intent"] <= timings["first_code"]
    # chat plays no command motion; at most its answer's emotion (face.play_motion, on by
    # default), and only now that the body is open
    assert chat["extra"]["motion"] is None or chat["extra"]["motion"].startswith("emotion_")
    if snr_db is None:
        assert chat["extra"]["reply"].startswith("I am BaBi")
    time.sleep(0.2)
    codes = [f["code"] for f in emulator.frames()]
    assert codes[1] == "00002+"  # after the connect stop, the open sequence began
    assert "01200+" not in codes and "01000+" not in codes  # the chat moved no wheel


def test_saying_stop_during_a_dance_stops_it(emulator, daemon_factory, tmp_path: Path) -> None:
    daemon = daemon_factory("--port", emulator.pty)
    gap = b"\x00\x00" * int(SAMPLE_RATE * 1.5)
    wav = write_wav(tmp_path / "dance-stop.wav", clip("dance").pcm, gap, clip("stop", seed=2).pcm)
    records = listen(daemon, wav)
    assert [r["extra"]["command"] for r in records] == ["dance", "stop"]
    time.sleep(0.2)
    frames = emulator.frames()
    assert frames[-1]["code"] == "00000+"
    moving = [f for f in frames if f["code"] != "00000+"]
    assert moving and frames[-1]["mono"] - moving[-1]["mono"] < 5  # stopped well before the 8 s dance ended
    status = json.loads(babi("status", "--json", "--socket", str(daemon.socket)).stdout)
    assert status["body"]["motion"] is None


def test_listen_errors_are_clear(daemon_factory, tmp_path: Path) -> None:
    daemon = daemon_factory()
    missing = babi("listen", str(tmp_path / "none.wav"), "--socket", str(daemon.socket))
    assert missing.returncode == 1 and "no such WAV file" in missing.stderr
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"RIFF not really a wav")
    bad = babi("listen", str(junk), "--socket", str(daemon.socket))
    assert bad.returncode == 1 and "not a WAV file" in bad.stderr
    assert daemon.proc.poll() is None


def test_a_spoken_stop_does_not_wait_for_the_chat_answer_before_it(emulator, daemon_factory, tmp_path: Path) -> None:
    """dance, a question the (slow, 5 s) chat server has not answered yet, then "stop": the
    stop reaches the body at once, not after the answer (it used to wait for it)."""
    from tests.test_daemon_chat import ChatServer

    server = ChatServer()
    server.mode = "slow"
    try:
        daemon = daemon_factory(
            "--port",
            emulator.pty,
            config=f'[chat]\nbackend = "openai"\nbase_url = "http://127.0.0.1:{server.port}"\nmodel = "m"\ntimeout_s = 8.0\n'
            "[voice]\nhalf_duplex = false\n",
        )
        gap = b"\x00\x00" * int(SAMPLE_RATE * 1.5)
        short = b"\x00\x00" * int(SAMPLE_RATE * 0.4)
        wav = write_wav(
            tmp_path / "dance-ask-stop.wav",
            clip("dance").pcm,
            gap,
            clip("what is the tallest mountain in the world", seed=3).pcm,
            short,
            clip("stop", seed=2).pcm,
        )
        records = listen(daemon, wav)
    finally:
        server.mode = "ok"
    by_command = {r["extra"]["command"]: r for r in records}
    assert {"dance", "stop"} <= set(by_command), [r["text"] for r in records]
    stop = by_command["stop"]
    timings = stop["extra"]["timings_ms"]
    # Heard -> acted on: nothing waited for the chat answer (it used to take the server's 5 s).
    assert timings["intent"] - timings["final_text"] < 100, timings
    frames = emulator.frames()
    first_stop_after_dance = next(
        f
        for f in frames
        if f["code"] == "00000+" and f["mono"] > min(g["mono"] for g in frames if g["code"] != "00000+")
    )
    moving = [f for f in frames if f["code"] != "00000+"]
    assert first_stop_after_dance["mono"] - moving[0]["mono"] < 6.0  # the 8 s dance was cut by the stop
    assert frames[-1]["code"] == "00000+"
