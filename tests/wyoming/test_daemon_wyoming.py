"""The daemon with Wyoming services: `babi listen` through a remote recognizer moves the
emulator on its pty, `babi say` speaks through a remote voice; each service killed ->
the daemon's local engines answer. And the wake word gate on `babi listen` files."""

from __future__ import annotations

import json
import time
from pathlib import Path

from tests.conftest import babi
from tests.voice.support import clip, needs_espeak
from tests.voice.test_daemon_voice import listen, write_wav

from .services import Service

pytestmark = needs_espeak


def status(daemon) -> dict:
    result = babi("status", "--json", "--socket", str(daemon.socket), env=daemon.env)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_remote_asr_and_tts_with_local_fallbacks(
    emulator, daemon_factory, tmp_path: Path, babi_asr: Service, babi_tts: Service
) -> None:
    wav_dir = tmp_path / "said"
    config = (
        f'[voice.asr]\nbackend = "wyoming"\nuri = "{babi_asr.uri}"\ntimeout_s = 2.0\nretry_s = 60.0\n'
        f'[speech]\nengine = "wyoming"\nuri = "{babi_tts.uri}"\nfallback = "wavfile"\nwav_dir = "{wav_dir}"\n'
        'player_command = ["true"]\ntimeout_s = 3.0\nretry_s = 60.0\n'
    )
    daemon = daemon_factory("--port", emulator.pty, config=config)
    assert status(daemon)["speech"]["engine"] == "wyoming+wavfile"
    opened = listen(daemon, write_wav(tmp_path / "open.wav", clip("open").pcm))
    assert [r["extra"]["command"] for r in opened] == ["open"]
    assert opened[0]["early_commit"]
    time.sleep(0.3)
    assert "00002+" in [f["code"] for f in emulator.frames()]
    assert status(daemon)["voice"]["asr"]["failing"] is False
    assert daemon.say("Are you happy?").stdout.strip() == "I am very happy to meet you."
    time.sleep(3.0)
    assert not list(wav_dir.glob("*.wav")), "the remote voice spoke, not the local one"

    babi_asr.kill()
    babi_tts.kill()
    turned = listen(daemon, write_wav(tmp_path / "turn.wav", clip("turn around").pcm))
    assert [r["extra"]["command"] for r in turned] == ["rotate"]
    assert status(daemon)["voice"]["asr"]["failing"] is True
    assert daemon.say("Are you happy?").stdout.strip() == "I am very happy to meet you."
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not list(wav_dir.glob("*.wav")):
        time.sleep(0.1)
    assert [p.name for p in wav_dir.glob("*.wav")] == ["0001-i-am-very-happy-to-meet-you.wav"]
    log = daemon.log()
    assert log.count("the local recognizer answers until it is back") == 1
    assert log.count("voice speaks until it is back") == 1


def test_the_wake_word_gate_on_the_daemons_voice(emulator, daemon_factory, tmp_path: Path, model_path) -> None:
    config = '[voice.wake]\nenabled = true\nengine = "micro"\nmodel = "alexa"\nwindow_s = 3.0\n'
    daemon = daemon_factory("--port", emulator.pty, config=config)
    assert listen(daemon, write_wav(tmp_path / "asleep.wav", clip("open").pcm)) == []
    time.sleep(0.3)
    assert all(f["code"] == "00000+" for f in emulator.frames())
    stopped = listen(daemon, write_wav(tmp_path / "stop.wav", clip("stop").pcm))
    assert [r["extra"]["command"] for r in stopped] == ["stop"]  # the stop word needs no wake word
    woken = listen(daemon, write_wav(tmp_path / "woken.wav", clip("alexa", voice="en").pcm, clip("open").pcm))
    assert [r["extra"]["command"] for r in woken] == ["open"]
    time.sleep(0.3)
    assert "00002+" in [f["code"] for f in emulator.frames()]
    wake = status(daemon)["voice"]["wake"]
    assert wake["wakes"] == 1 and wake["refused"] == 1


async def test_doctor_checks_the_configured_services(babi_asr: Service, tmp_path: Path) -> None:
    from babi.config import parse_config
    from babi.doctor import check_integrations
    from tests.mqtt.broker import free_port

    assert (await check_integrations(parse_config(""))).ok
    found = await check_integrations(parse_config(f'[voice.asr]\nbackend = "wyoming"\nuri = "{babi_asr.uri}"\n'))
    assert found.ok and "asr babi-vosk" in found.detail
    dead = f"tcp://127.0.0.1:{free_port()}"
    found = await check_integrations(parse_config(f'[speech]\nengine = "wyoming"\nuri = "{dead}"\n'))
    assert not found.ok and "speech.uri" in found.detail and "unreachable" in found.detail
    found = await check_integrations(parse_config(f'[speech]\nengine = "wyoming"\nuri = "{babi_asr.uri}"\n'))
    assert not found.ok and "offers no tts" in found.detail
    found = await check_integrations(parse_config(f"[mqtt]\nenabled = true\nport = {free_port()}\n"))
    assert not found.ok and found.optional and "MQTT broker" in found.detail
