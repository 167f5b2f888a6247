"""A missing microphone is not fatal: text-only, said once, in `babi status`, and a microphone
that appears later (an ALSA capture device defined after start) is used."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

from tests.conftest import babi, start_daemon

from .support import MODEL, clip, needs_espeak, needs_model

pytestmark = [needs_model, needs_espeak]


def status(daemon) -> dict:
    return json.loads(babi("status", "--json", "--socket", str(daemon.socket), env=daemon.env).stdout)


def test_no_microphone_then_one_plugged_in(tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    daemon = start_daemon(
        tmp_path,
        config='[voice]\ninput = "mic"\ndevice = "filemic"\nhalf_duplex = false\n',
        env={"HOME": str(home), "BABI_VOSK_MODEL": str(MODEL)},
    )
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not status(daemon)["voice"].get("error"):
            time.sleep(0.2)
        voice = status(daemon)["voice"]
        assert voice["state"] == "text only, retrying" and "filemic" in voice["error"]
        assert daemon.say("open").stdout.strip() == "Hello, I am BaBi."  # text still works
        text = babi("status", "--socket", str(daemon.socket), env=daemon.env).stdout
        assert "voice:  mic - " in text and "filemic" in text
        # "Plug in" the microphone: the device appears in ALSA's config.
        raw = tmp_path / "mic.raw"
        raw.write_bytes(clip("close").pcm)
        (home / ".asoundrc").write_text(
            f'pcm.filemic {{\n type file\n slave.pcm "null"\n file "/dev/null"\n infile "{raw}"\n format "raw"\n}}\n'
        )
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline:
            voice = status(daemon)["voice"]
            if voice["error"] is None and voice["heard"] >= 1:
                break
            time.sleep(0.5)
        assert voice["error"] is None and voice["heard"] >= 1 and voice["state"] == "listening", voice
        assert daemon.proc.poll() is None
    finally:
        log = daemon.stop()
    assert daemon.proc.returncode == 128 + signal.SIGTERM, log
    assert log.count("voice input off, text only") == 1 and "works now; listening" in log
    assert "died" not in log
