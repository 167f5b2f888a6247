"""`babi doctor` against real parts: the emulator's pty, a daemon, an HTTP chat server."""

from __future__ import annotations

import json
from pathlib import Path

from tests.conftest import babi, start_daemon
from tests.test_daemon_chat import ChatServer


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
