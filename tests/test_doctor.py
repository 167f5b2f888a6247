"""`babi doctor` against real parts: the emulator's pty, a daemon, an HTTP chat server."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from aiohttp import web

from babi import doctor
from babi.config import parse_config
from tests.conftest import REPO, babi, start_daemon
from tests.support.faulty_chat import refused_url
from tests.test_daemon_chat import ChatServer
from tests.voice.support import MODEL


def findings(*args: str) -> tuple[int, dict[str, dict]]:
    result = babi("doctor", "--json", *args)
    return result.returncode, {f["part"]: f for f in json.loads(result.stdout)}


def test_serial_port_checks(emulator, tmp_path: Path) -> None:
    rc, found = findings("--port", emulator.pty, "--socket", str(tmp_path / "none.sock"))
    assert found["body"]["ok"] and emulator.pty in found["body"]["detail"]
    assert found["daemon"]["ok"] is False and found["daemon"]["optional"] and "babi run" in found["daemon"]["fix"]
    rc, found = findings("--port", str(tmp_path / "ttyUSB9"))
    assert rc == 1
    assert found["body"]["ok"] is False and "does not exist" in found["body"]["detail"]
    assert "/dev/serial/by-id" in found["body"]["fix"]


def test_running_daemon_and_chat_backends(tmp_path: Path) -> None:
    server = ChatServer()
    try:
        config = tmp_path / "c.toml"
        config.write_text(f'[chat]\nbackend = "ollama"\nbase_url = "http://127.0.0.1:{server.port}"\nmodel = "m"\n')
        daemon = start_daemon(tmp_path)
        try:
            rc, found = findings("--config", str(config), "--socket", str(daemon.socket))
            assert found["daemon"]["ok"] and "connected" in found["daemon"]["detail"]
        finally:
            daemon.stop()
        # Ollama's /api/tags is not served by the test server: HTTP 404 is reported, not hidden.
        assert found["chat"]["ok"] is False and "HTTP 404" in found["chat"]["detail"]
        config.write_text(
            f'[chat]\nbackend = "openai"\nbase_url = "http://127.0.0.1:{server.port}"\nmodel = "m"\n'
            f'api_key_env = "BABI_DOCTOR_KEY_UNSET"\n'
        )
        rc, found = findings("--config", str(config))
        assert rc == 1 and found["chat"]["ok"] is False
        assert (
            "BABI_DOCTOR_KEY_UNSET" in found["chat"]["detail"]
            and "export BABI_DOCTOR_KEY_UNSET" in found["chat"]["fix"]
        )
    finally:
        server.close()


def test_ble_without_dbus_says_what_to_start(tmp_path: Path) -> None:
    config = tmp_path / "c.toml"
    config.write_text('[transport]\nkind = "ble"\n[transport.ble]\nname = "HMSoft"\n[speech]\nengine = "null"\n')
    result = babi(
        "doctor", "--json", "--config", str(config), env={"DBUS_SYSTEM_BUS_ADDRESS": f"unix:path={tmp_path}/no-bus"}
    )
    found = {f["part"]: f for f in json.loads(result.stdout)}
    assert result.returncode == 1
    assert found["body"]["ok"] is False and "D-Bus" in found["body"]["detail"]
    assert "systemctl start" in found["body"]["fix"]
    assert found["speech"]["ok"]


# --- every check, run in-process against real parts (each `test_check_*` runs that check) ---


def cfg(text: str = "", tmp: Path | None = None):
    return parse_config(text, base_dir=tmp)


@pytest.mark.skipif(MODEL is None, reason="the vosk model is not installed")
async def test_check_model_finds_the_installed_model_and_says_how_to_get_a_missing_one(tmp_path: Path) -> None:
    found = await doctor.check_model(cfg())
    assert found.ok and str(MODEL) in found.detail
    missing = await doctor.check_model(cfg(f'[voice.asr]\nmodel_path = "{tmp_path / "none"}"\n'))
    assert not missing.ok and missing.optional and "voice.asr.model_path" in missing.detail
    assert "babi model download" in missing.fix


MIC = """
import asyncio, dataclasses, json
from babi import doctor
from babi.config import parse_config
print(json.dumps(dataclasses.asdict(asyncio.run(doctor.check_microphone(parse_config(""))))))
"""


def _mic_finding(home: Path) -> dict:
    home.mkdir(exist_ok=True)
    out = subprocess.run(
        [sys.executable, "-c", MIC],
        capture_output=True,
        text=True,
        env={**os.environ, "HOME": str(home), "PYTHONPATH": str(REPO)},
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_check_microphone_without_and_with_a_capture_device(tmp_path: Path) -> None:
    none = _mic_finding(tmp_path / "bare")
    assert none["ok"] is False and none["optional"] and "no capture device" in none["detail"]
    home = tmp_path / "with-mic"
    home.mkdir()
    raw = tmp_path / "in.raw"
    raw.write_bytes(b"\0" * 3200)
    (home / ".asoundrc").write_text(
        f'pcm.filemic {{\n type file\n slave.pcm "null"\n file "/dev/null"\n infile "{raw}"\n format "raw"\n}}\n'
    )
    found = _mic_finding(home)
    assert found["ok"] and "capture device" in found["detail"]


async def test_check_speech_for_each_engine_and_player(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert (await doctor.check_speech(cfg('[speech]\nengine = "null"\n'))).ok
    missing = await doctor.check_speech(cfg('[speech]\nengine = "pyttsx3"\n[audio]\ncommand = ["no-such-player"]\n'))
    assert not missing.ok and "'no-such-player'" in missing.detail and "audio.player" in missing.fix
    card = await doctor.check_speech(cfg('[speech]\nengine = "pyttsx3"\n'))
    if Path("/dev/snd").is_dir():
        assert card.ok
    else:
        assert not card.ok and card.optional and "no sound card" in card.detail
    assert (await doctor.check_speech(cfg('[speech]\nengine = "pyttsx3"\n[audio]\nplayer = "null"\n'))).ok
    monkeypatch.setenv("PATH", str(tmp_path))  # a host without the espeak-ng program
    wav = await doctor.check_speech(cfg('[speech]\nengine = "wavfile"\n[audio]\nplayer = "null"\n'))
    assert not wav.ok and "apt install espeak-ng" in wav.fix


async def test_check_transport_for_the_emulator_a_pty_and_a_missing_port(emulator, tmp_path: Path) -> None:
    assert (await doctor.check_transport(cfg())).ok
    pty = await doctor.check_transport(cfg(), port=emulator.pty)
    assert pty.ok and emulator.pty in pty.detail
    gone = await doctor.check_transport(cfg(), port=str(tmp_path / "ttyUSB7"))
    assert not gone.ok and "does not exist" in gone.detail


@pytest.fixture
async def models_server() -> AsyncIterator[str]:
    async def models(request: web.Request) -> web.Response:
        if request.headers.get("Authorization") != "Bearer right":
            return web.json_response({"error": "bad key"}, status=401)
        return web.json_response({"data": [{"id": "m"}]})

    app = web.Application()
    app.router.add_get("/v1/models", models)
    runner = web.AppRunner(app)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    try:
        yield f"http://127.0.0.1:{runner.addresses[0][1]}"
    finally:
        await runner.cleanup()


async def test_check_chat_for_every_answer_a_server_can_give(models_server: str, monkeypatch) -> None:
    assert (await doctor.check_chat(cfg())).ok
    plugin = await doctor.check_chat(cfg('[chat]\nbackend = "my_plugin"\n'))
    assert plugin.ok and plugin.optional and "plugin" in plugin.detail

    def openai(url: str, key_env: str = "BABI_TEST_KEY") -> str:
        return f'[chat]\nbackend = "openai"\nbase_url = "{url}"\nmodel = "m"\napi_key_env = "{key_env}"\n'

    monkeypatch.delenv("BABI_TEST_KEY", raising=False)
    unset = await doctor.check_chat(cfg(openai(models_server)))
    assert not unset.ok and not unset.optional and "export BABI_TEST_KEY" in unset.fix
    monkeypatch.setenv("BABI_TEST_KEY", "wrong")
    refused = await doctor.check_chat(cfg(openai(models_server)))
    assert not refused.ok and "HTTP 401" in refused.detail
    monkeypatch.setenv("BABI_TEST_KEY", "right")
    assert (await doctor.check_chat(cfg(openai(models_server)))).ok
    down = await doctor.check_chat(cfg(openai(refused_url())))
    assert not down.ok and down.optional and "cannot reach" in down.detail
    ollama = await doctor.check_chat(cfg(f'[chat]\nbackend = "ollama"\nbase_url = "{models_server}"\nmodel = "m"\n'))
    assert not ollama.ok and ollama.optional and "HTTP 404" in ollama.detail


async def test_check_daemon_running_absent_and_not_a_socket(daemon_factory, tmp_path: Path) -> None:
    absent = await doctor.check_daemon(cfg(), str(tmp_path / "none.sock"))
    assert not absent.ok and absent.optional and "babi run" in absent.fix
    plain = tmp_path / "plain"
    plain.write_text("x")
    odd = await doctor.check_daemon(cfg(), str(plain))
    assert not odd.ok and "not a socket" in odd.detail
    daemon = await asyncio.to_thread(daemon_factory)
    running = await doctor.check_daemon(cfg(), str(daemon.socket))
    assert running.ok and f"pid {daemon.proc.pid}" in running.detail


async def test_run_checks_runs_every_check_and_none_crashes(tmp_path: Path) -> None:
    findings = await doctor.run_checks(cfg(), socket=str(tmp_path / "none.sock"))
    assert len(findings) == len(doctor.CHECKS) and {"vosk model", "microphone", "speech", "body", "chat", "daemon"} <= {
        f.part for f in findings
    }
    assert not [f for f in findings if "the check itself failed" in f.detail]


def test_every_check_has_a_test_that_runs_it() -> None:
    """Here (`test_check_*`) or next to the part it checks (a test that calls it)."""
    here = {name for name in globals() if name.startswith("test_check_")}
    calls = "\n".join(p.read_text() for p in (REPO / "tests").rglob("test_*.py") if p.name != "test_doctor.py")
    for check in doctor.CHECKS:
        name = check.__name__
        assert any(t.startswith(f"test_{name}") for t in here) or f"{name}(" in calls, f"{name} has no test"
