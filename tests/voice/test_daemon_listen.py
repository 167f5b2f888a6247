"""`listen` requests: checked before anything heavy, one answer for missing and unreadable files,
and `babi listen` says why nothing was heard."""

from __future__ import annotations

import asyncio
import os
import wave
from pathlib import Path

import pytest

from babi.config import parse_config
from babi.daemon import Daemon
from babi.transport.emulator import EmulatorTransport
from babi.voice import asr
from babi.voice.capture.source import SAMPLE_RATE
from firmware_emulator.emulator import Emulator
from tests.conftest import babi

from .support import clip, needs_espeak, needs_model


@pytest.fixture
async def daemon(tmp_path: Path):
    config = parse_config('[speech]\nengine = "null"\n[audio]\nplayer = "null"\n', base_dir=tmp_path)
    daemon = Daemon(config, socket=tmp_path / "babi.sock", transport=EmulatorTransport(Emulator()))
    await daemon.start()
    try:
        yield daemon
    finally:
        await daemon.close()


async def test_bad_paths_are_refused_before_the_model_loads_and_alike(daemon: Daemon, tmp_path: Path) -> None:
    asr._models.clear()
    fifo = tmp_path / "fifo.wav"
    os.mkfifo(fifo)  # opening it for reading would block: it must not hang the check
    dangling = tmp_path / "dangling.wav"
    dangling.symlink_to(tmp_path / "gone.wav")
    answers = {}
    for name, path in {
        "missing": tmp_path / "missing.wav",
        "directory": tmp_path,
        "fifo": fifo,
        "dangling": dangling,
        "under a file": tmp_path / "babi.sock" / "x.wav",
    }.items():
        reply = await asyncio.wait_for(daemon.control.serve_line(f'{{"type": "listen", "path": "{path}"}}'.encode()), 5)
        assert reply["ok"] is False
        answers[name] = reply["error"].replace(str(path), "PATH")
    assert len(set(answers.values())) == 1, answers
    assert "does not exist or the daemon may not read it" in answers["missing"]
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"RIFF not really a wav")
    reply = await daemon.control.serve_line(f'{{"type": "listen", "path": "{junk}"}}'.encode())
    assert reply["ok"] is False and "not a PCM WAV file" in reply["error"]
    relative = await daemon.control.serve_line(b'{"type": "listen", "path": "talk.wav"}')
    assert relative["ok"] is False and "must be absolute" in relative["error"]
    flag = await daemon.control.serve_line(f'{{"type": "listen", "path": "{junk}", "realtime": "yes"}}'.encode())
    assert flag["ok"] is False and "'realtime' must be true or false" in flag["error"]
    assert asr._models == {}, "a refused request loaded the speech model"


def _wav(path: Path, *pcms: bytes) -> Path:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(SAMPLE_RATE)
        for pcm in pcms:
            w.writeframes(pcm)
    return path


@needs_model
@needs_espeak
def test_listen_says_why_when_half_duplex_dropped_everything(daemon_factory, tmp_path: Path) -> None:
    # Speech lasts as long as its audio would (speech.realtime), so BaBi talks while the file plays.
    daemon = daemon_factory(config="[voice]\nhalf_duplex = true\n")
    wav = _wav(tmp_path / "open.wav", clip("open").pcm)
    talking = daemon.say("tell me a joke")
    assert talking.returncode == 0
    result = babi("listen", str(wav), "--socket", str(daemon.socket), timeout=120)
    assert result.returncode == 1, result.stdout
    assert "nothing was heard" in result.stderr and "while BaBi was speaking" in result.stderr
    assert "voice.half_duplex" in result.stderr
