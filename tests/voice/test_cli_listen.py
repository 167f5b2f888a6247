"""`babi listen` as a user runs it: a real subprocess on WAV files, stdin and the microphone."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
import soxr

from babi.cli.listen import UtteranceRecord, listen, standalone_handler
from babi.config import VoiceConfig
from babi.intents import command_phrases
from babi.voice.asr import AsrConfig
from babi.voice.capture import PcmBufferSource
from babi.voice.frontend import Heard

from .support import MODEL, clip, needs_espeak, needs_model

REPO = Path(__file__).resolve().parents[2]
pytestmark = needs_espeak


def babi(
    *args: str, stdin: bytes | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[bytes]:
    full_env = dict(os.environ, PYTHONPATH=str(REPO), **(env or {}))
    return subprocess.run(
        [sys.executable, "-m", "babi", *args], input=stdin, capture_output=True, env=full_env, timeout=120
    )


@pytest.fixture
def speech_wav(tmp_path: Path) -> Path:
    """ "open", a chat sentence and "close", written as 44.1 kHz stereo to exercise conversion."""
    pcm = clip("open").pcm + clip("are you happy", "en-gb", 170).pcm + clip("close", "en+f3", 140).pcm
    x = np.frombuffer(pcm, "<i2").astype(np.float32) / 32768
    y = soxr.resample(x, 16000, 44100)
    stereo = (np.repeat(y[:, None], 2, axis=1) * 32767).astype("<i2")
    path = tmp_path / "speech.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(44100)
        w.writeframes(stereo.tobytes())
    return path


@needs_model
def test_listen_file_prints_one_json_record_per_utterance(speech_wav: Path) -> None:
    out = babi("listen", str(speech_wav), "--standalone", "--fast", "--json")
    assert out.returncode == 0, out.stderr.decode()
    records = [json.loads(line) for line in out.stdout.decode().splitlines()]
    assert next(r["text"] for r in records) == "open" and records[-1]["text"] == "close"
    assert len(records) == 3 and records[1]["mode"] == "free"
    assert records[0]["early_commit"] and records[0]["latency_ms"] is None
    assert records[0]["intent"] == "command" and records[0]["command"] == "open"
    assert records[0]["settings"]["noise_suppression"] == 4 and records[0]["settings"]["grammar_sentences"] > 100
    # A bare "open" may still go on ("open ... please"): it ends after the longer silence.
    assert 0 < records[0]["final_after_ms"] < records[0]["settings"]["continued_end_silence_ms"] + 150
    assert set(records[0]) >= {"text", "mode", "early_commit", "speech_start_s", "speech_end_s", "final_after_ms"}


@needs_model
def test_listen_raw_pcm_on_stdin_at_8k() -> None:
    x = np.frombuffer(clip("close").pcm, "<i2").astype(np.float32) / 32768
    raw = (soxr.resample(x, 16000, 8000) * 32767).astype("<i2").tobytes()
    out = babi("listen", "-", "--rate", "8000", "--standalone", "--fast", stdin=raw)
    assert out.returncode == 0, out.stderr.decode()
    assert "'close'" in out.stdout.decode() and "command end" in out.stdout.decode()


def test_listen_errors_name_the_problem(tmp_path: Path) -> None:
    out = babi("listen", str(tmp_path / "nope.wav"), "--standalone")
    assert out.returncode == 1 and b"no such WAV file" in out.stderr
    out = babi("listen", "--standalone")
    assert out.returncode == 1 and b"give a WAV file, - for stdin, or --mic" in out.stderr
    out = babi("listen", str(tmp_path / "nope.wav"))
    assert out.returncode == 1 and b"no such WAV file" in out.stderr


def test_listen_mic_with_an_unknown_device_lists_the_devices(tmp_path: Path) -> None:
    env = {"BABI_MODELS_DIR": str(tmp_path)}
    if MODEL is not None:
        env["BABI_VOSK_MODEL"] = str(MODEL)
    out = babi("listen", "--mic", "--device", "no-such-mic", "--standalone", env=env)
    assert out.returncode == 1
    assert b"no input device 'no-such-mic'" in out.stderr and b"Input devices:" in out.stderr


def test_listen_without_a_model_prints_the_fix(tmp_path: Path, speech_wav: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO), BABI_MODELS_DIR=str(tmp_path))
    env.pop("BABI_VOSK_MODEL", None)
    out = subprocess.run(
        [sys.executable, "-m", "babi", "listen", str(speech_wav), "--standalone", "--fast"],
        capture_output=True,
        env=env,
        timeout=60,
    )
    assert out.returncode == 1 and b"run `babi model download en`" in out.stderr


@needs_model
async def test_the_handler_is_injectable() -> None:
    """What the daemon path does: its own handler fills the record's extra fields."""
    import io

    base = standalone_handler(paced=False)

    async def daemon_like(heard: Heard) -> UtteranceRecord:
        record = await base(heard)
        record.extra["intent"] = heard.text if heard.text in command_phrases() else "chat"
        return record

    out = io.StringIO()
    n = await listen(
        PcmBufferSource(clip("open").pcm + clip("are you happy").pcm),
        daemon_like,
        voice=VoiceConfig(asr=AsrConfig(model_path=MODEL)),
        commands=list(command_phrases()),
        out=out,
        as_json=True,
    )
    records = [json.loads(line) for line in out.getvalue().splitlines()]
    assert n == 2 and [r["extra"]["intent"] for r in records] == ["open", "chat"]


@needs_model
def test_standalone_builds_the_front_end_of_the_config_file(tmp_path: Path) -> None:
    """`--standalone --config FILE`: the file's [voice] settings and its own commands."""
    config = tmp_path / "babi.toml"
    config.write_text(
        "[voice]\nnoise_suppression = 2\n[voice.asr]\nbatch_ms = 120\n[voice.decision]\nsink_words = 500\n"
        '[commands.wave]\nphrases = ["wave hello"]\nmotion = "nod"\n'
    )
    path = tmp_path / "wave.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(clip("wave hello").pcm + clip("come on").pcm)
    out = babi("listen", str(path), "--standalone", "--fast", "--json", "--config", str(config))
    assert out.returncode == 0, out.stderr.decode()
    records = [json.loads(line) for line in out.stdout.decode().splitlines()]
    assert [(r["intent"], r["command"]) for r in records] == [("command", "wave"), ("command", "come_on")]
    assert records[0]["settings"]["noise_suppression"] == 2 and records[0]["settings"]["sink_words"] == 500
    assert records[0]["settings"]["batch_ms"] == 120
