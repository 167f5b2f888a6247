"""End to end on a real broker: mosquitto on loopback, the daemon as a subprocess, the
emulator on a pty, and mosquitto_pub / mosquitto_sub as Home Assistant's stand-ins."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from tests.conftest import DaemonProcess, EmulatorProcess, babi, start_daemon, start_emulator

from .broker import PASSWORD, USER, Broker, Subscriber, make_certificates, needs_mosquitto
from .ha_schema import check

pytestmark = needs_mosquitto


def mqtt_config(broker: Broker, node: str, *extra: str) -> str:
    lines = [
        "[mqtt]",
        "enabled = true",
        'host = "127.0.0.1"',
        f"port = {broker.port}",
        f'username = "{USER}"',
        'password_env = "BABI_TEST_MQTT_PASSWORD"',
        f'node_id = "{node}"',
        "backoff_initial_s = 0.2",
        "backoff_max_s = 1.0",
        *extra,
    ]
    return "\n".join(lines) + "\n"


def run_daemon(tmp: Path, emulator: EmulatorProcess | None, broker: Broker, node: str, *extra: str) -> DaemonProcess:
    tmp.mkdir(parents=True, exist_ok=True)
    args = ("--port", emulator.pty) if emulator else ()
    return start_daemon(tmp, *args, config=mqtt_config(broker, node, *extra), env={"BABI_TEST_MQTT_PASSWORD": PASSWORD})


def status(daemon: DaemonProcess) -> dict:
    result = babi("status", "--json", "--socket", str(daemon.socket), env=daemon.env)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def wait_until(predicate, timeout: float = 10.0, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"{what} not met within {timeout} s")


def wait_mqtt_connected(daemon: DaemonProcess, connects: int = 1, timeout: float = 15.0) -> dict:
    return wait_until(
        lambda: (s := status(daemon)["mqtt"]) and s["connected"] and s["connects"] >= connects and s,
        timeout,
        f"MQTT connect #{connects}",
    )


@pytest.fixture
def daemons():
    started: list[DaemonProcess] = []
    emulators: list[EmulatorProcess] = []
    yield started, emulators
    for d in started:
        d.stop()
    for e in emulators:
        e.stop()


def test_discovery_seen_by_a_subscriber_is_valid_and_a_button_press_moves_the_body(
    tmp_path: Path, broker: Broker, daemons
) -> None:
    started, emulators = daemons
    emulator = start_emulator(tmp_path / "frames.jsonl")
    emulators.append(emulator)
    # A retained command left on the broker must not replay each time babi connects.
    broker.publish("babi/kitchen/motion", "dance", "-r")
    daemon = run_daemon(tmp_path / "d", emulator, broker, "kitchen")
    started.append(daemon)
    wait_mqtt_connected(daemon)
    time.sleep(0.3)
    assert "ignoring a retained message on babi/kitchen/motion" in daemon.log()
    assert all(f["code"] == "00000+" for f in emulator.frames())

    broker.publish("babi/kitchen/motion", None, "-r")
    retained = dict(broker.subscribe(["homeassistant/#", "babi/kitchen/#"], wait_s=2))
    discovery = {t: json.loads(p) for t, p in retained.items() if t.startswith("homeassistant/")}
    assert len(discovery) >= 15
    problems = [p for t, payload in discovery.items() for p in check(t, payload)]
    assert problems == []
    assert retained["babi/kitchen/availability"] == "online"
    assert retained["babi/kitchen/state/link"] == "connected"
    assert retained["babi/kitchen/state/motion"] == "idle"
    assert retained["babi/kitchen/state/speaking"] == "OFF"
    assert retained["babi/kitchen/state/face"] == "pleasure"

    # Press the "Open" button exactly as Home Assistant would: its own command topic and payload.
    button = discovery["homeassistant/button/babi_kitchen/command_open/config"]
    watch = Subscriber(broker, ["babi/kitchen/#"], tmp_path / "watch.txt")
    try:
        time.sleep(0.3)
        broker.publish(button["command_topic"], button["payload_press"])
        wait_until(lambda: any(f["code"] == "00002+" for f in emulator.frames()), 5, "00002+ on the pty")
        seen = watch.wait_for(
            lambda ms: (
                ("babi/kitchen/state/motion", "open") in ms
                and ("babi/kitchen/state/reply", "Hello, I am BaBi.") in ms
                and ("babi/kitchen/state/heard", "open") in ms
            )
        )
        result = next(json.loads(p) for t, p in seen if t == "babi/kitchen/result")
        assert result["ok"] and result["request"] == "say" and result["command"] == "open"
        watch.wait_for(
            lambda ms: ms.index(("babi/kitchen/state/motion", "open")) < _last(ms, "babi/kitchen/state/motion", "idle"),
            8,
        )
    finally:
        watch.close()
    codes = [f["code"] for f in emulator.frames()]
    assert codes[1:8] == ["00002+", "00000+", "00002+", "00000+", "00002+", "00000+", "00010+"]
    assert codes[-1] == "00000+"


def _last(messages: list[tuple[str, str]], topic: str, payload: str) -> int:
    return max((i for i, m in enumerate(messages) if m == (topic, payload)), default=-1)


def test_say_motion_face_and_bad_input_over_mqtt(tmp_path: Path, broker: Broker, daemons) -> None:
    started, emulators = daemons
    emulator = start_emulator(tmp_path / "frames.jsonl")
    emulators.append(emulator)
    daemon = run_daemon(tmp_path / "d", emulator, broker, "hall")
    started.append(daemon)
    wait_mqtt_connected(daemon)
    watch = Subscriber(broker, ["babi/hall/result", "babi/hall/state/#"], tmp_path / "watch.txt")
    try:
        time.sleep(0.3)
        broker.publish("babi/hall/say", "Are you happy?")
        watch.wait_for(lambda ms: ("babi/hall/state/reply", "I am very happy to meet you.") in ms)
        broker.publish("babi/hall/face", "sadness")
        watch.wait_for(lambda ms: ("babi/hall/state/face", "sadness") in ms)
        assert status(daemon)["face"]["emotion"] == "sadness"
        broker.publish("babi/hall/motion", "rotation")
        wait_until(lambda: any(f["code"] == "01200+" for f in emulator.frames()), 5, "rotation on the pty")
        broker.publish("babi/hall/stop", "PRESS")
        wait_until(lambda: emulator.frames()[-1]["code"] == "00000+", 3, "stopped")
        stopped_at = len(emulator.frames())

        # Bad input of every kind: a clear error on the result topic, the daemon lives on.
        broker.publish("babi/hall/motion", "moonwalk")
        broker.publish("babi/hall/face", "boredom")
        broker.publish("babi/hall/say", "")
        broker.publish("babi/hall/say", "x" * 5000)
        seen = watch.wait_for(lambda ms: sum(t == "babi/hall/result" and '"ok": false' in p for t, p in ms) >= 4)
        errors = [json.loads(p)["error"] for t, p in seen if t == "babi/hall/result" and '"ok": false' in p]
        assert any("moonwalk" in e for e in errors)
        assert any("boredom" in e and "pleasure" in e for e in errors)
        assert any("non-empty string 'text'" in e for e in errors)
        assert any("too long" in e for e in errors)
        time.sleep(0.5)
        assert all(f["code"] == "00000+" for f in emulator.frames()[stopped_at:])
        assert status(daemon)["body"]["motion"] is None
    finally:
        watch.close()
    assert daemon.proc.poll() is None


def test_broker_killed_mid_dance_the_body_stops_and_babi_reconnects(tmp_path: Path, broker: Broker, daemons) -> None:
    started, emulators = daemons
    emulator = start_emulator(tmp_path / "frames.jsonl")
    emulators.append(emulator)
    daemon = run_daemon(tmp_path / "d", emulator, broker, "den")
    started.append(daemon)
    wait_mqtt_connected(daemon)

    broker.publish("babi/den/motion", "dance")
    wait_until(lambda: status(daemon)["body"]["motion"] == "dance", 5, "dancing")
    time.sleep(1.0)
    t_kill = time.monotonic()
    broker.kill()
    wait_until(lambda: status(daemon)["body"]["motion"] is None, 3, "the dance stopped")
    time.sleep(0.3)
    frames = emulator.frames()
    assert frames[-1]["code"] == "00000+"
    stop_frame = next(f for f in frames if f["mono"] >= t_kill and f["code"] == "00000+")
    assert stop_frame["mono"] - t_kill < 1.0  # the dance had ~7 s to go
    assert any(f["code"] != "00000+" and f["mono"] < t_kill for f in frames)

    # The broker is gone: babi runs on, speaks and moves through its socket.
    down = status(daemon)
    assert down["mqtt"]["connected"] is False and down["mqtt"]["last_error"]
    assert daemon.say("Are you happy?").stdout.strip() == "I am very happy to meet you."
    time.sleep(1.5)  # a few reconnect attempts with backoff

    broker.start()  # same port, empty: no persistence, every retained message is gone
    wait_mqtt_connected(daemon, connects=2)
    retained = dict(broker.subscribe(["homeassistant/#", "babi/den/#"], wait_s=2))
    assert retained["babi/den/availability"] == "online"
    assert retained["babi/den/state/link"] == "connected"
    assert retained["babi/den/state/reply"] == "I am very happy to meet you."
    assert "homeassistant/button/babi_den/motion_dance/config" in retained
    n = len(emulator.frames())
    broker.publish("babi/den/motion", "rotation")
    wait_until(lambda: any(f["code"] == "01200+" for f in emulator.frames()[n:]), 5, "a press after the reconnect")
    log = daemon.log()
    assert log.count("MQTT broker 127.0.0.1") >= 3
    assert "lost" in log and "stopping motion started over MQTT" in log
    assert log.count("still unreachable") == 0 or "DEBUG" in log  # one warning, not one per attempt


def test_two_daemons_on_one_broker_stay_apart_by_node_id(tmp_path: Path, broker: Broker, daemons) -> None:
    started, emulators = daemons
    emu_a = start_emulator(tmp_path / "a.jsonl")
    emu_b = start_emulator(tmp_path / "b.jsonl")
    emulators += [emu_a, emu_b]
    a = run_daemon(tmp_path / "a", emu_a, broker, "alpha")
    b = run_daemon(tmp_path / "b", emu_b, broker, "beta")
    started += [a, b]
    wait_mqtt_connected(a)
    wait_mqtt_connected(b)
    retained = dict(broker.subscribe(["homeassistant/#"], wait_s=2))
    ids = [json.loads(p)["unique_id"] for p in retained.values()]
    assert len(ids) == len(set(ids))
    assert any("babi_alpha" in t for t in retained) and any("babi_beta" in t for t in retained)
    broker.publish("babi/beta/motion", "rotation")
    wait_until(lambda: any(f["code"] == "01200+" for f in emu_b.frames()), 5, "beta turns")
    time.sleep(0.5)
    assert all(f["code"] == "00000+" for f in emu_a.frames())


def test_broker_down_at_start_and_a_wrong_password_leave_babi_running(tmp_path: Path, daemons) -> None:
    started, emulators = daemons
    emulator = start_emulator(tmp_path / "frames.jsonl")
    emulators.append(emulator)
    broker = Broker(tmp_path / "broker")  # not started yet
    daemon = run_daemon(tmp_path / "d", emulator, broker, "attic")
    started.append(daemon)
    assert daemon.say("Are you happy?").stdout.strip() == "I am very happy to meet you."
    assert status(daemon)["mqtt"]["connected"] is False
    broker.start()
    try:
        wait_mqtt_connected(daemon)
    finally:
        broker.stop()
    assert daemon.log().count("unreachable") == 1

    broker2 = Broker(tmp_path / "broker2")
    broker2.start()
    try:
        (tmp_path / "w").mkdir()
        wrong = start_daemon(
            tmp_path / "w", config=mqtt_config(broker2, "cellar"), env={"BABI_TEST_MQTT_PASSWORD": "wrong"}
        )
        started.append(wrong)
        wait_until(lambda: "refused babi's login" in wrong.log(), 10, "a login error in the log")
        assert status(wrong)["mqtt"]["connected"] is False
        assert wrong.say("open").returncode == 0
    finally:
        broker2.stop()


def test_config_errors_name_the_key(tmp_path: Path) -> None:
    loose = tmp_path / "pw"
    loose.write_text("secret\n")
    loose.chmod(0o644)
    config = tmp_path / "c.toml"
    config.write_text(f'[mqtt]\nenabled = true\npassword_file = "{loose}"\n[speech]\nengine = "null"\n')
    result = babi("run", "--config", str(config), "--socket", str(tmp_path / "s.sock"), timeout=30)
    assert result.returncode != 0
    assert "mqtt.password_file" in result.stderr and "chmod 600" in result.stderr
    config.write_text('[mqtt]\nnode_id = "my robot"\n')
    result = babi("run", "--config", str(config), "--socket", str(tmp_path / "s.sock"), timeout=30)
    assert result.returncode != 0 and "mqtt.node_id" in result.stderr and f"{config}:2" in result.stderr


def test_tls_broker_with_a_password_file(tmp_path: Path, daemons) -> None:
    started, _ = daemons
    broker = Broker(tmp_path / "broker", tls=make_certificates(tmp_path / "certs"))
    broker.start()
    try:
        password = tmp_path / "mqtt-password"
        password.write_text(PASSWORD + "\n")
        password.chmod(0o600)
        (tmp_path / "d").mkdir()
        daemon = start_daemon(
            tmp_path / "d",
            config=mqtt_config(broker, "vault").replace(
                'password_env = "BABI_TEST_MQTT_PASSWORD"',
                f'password_file = "{password}"\ntls = true\ntls_ca_file = "{broker.tls["ca"]}"',
            ),
        )
        started.append(daemon)
        wait_mqtt_connected(daemon)
        retained = dict(broker.subscribe(["babi/vault/#"], wait_s=2))
        assert retained["babi/vault/availability"] == "online"
        assert "New client connected" in broker.log_text()
    finally:
        broker.stop()


def test_tls_with_an_unknown_ca_is_refused_and_babi_runs_on(tmp_path: Path, daemons) -> None:
    started, _ = daemons
    broker = Broker(tmp_path / "broker", tls=make_certificates(tmp_path / "certs"))
    other_ca = make_certificates(tmp_path / "other")["ca"]
    broker.start()
    try:
        (tmp_path / "d").mkdir()
        daemon = start_daemon(
            tmp_path / "d",
            config=mqtt_config(broker, "vault", "tls = true", f'tls_ca_file = "{other_ca}"'),
            env={"BABI_TEST_MQTT_PASSWORD": PASSWORD},
        )
        started.append(daemon)
        wait_until(lambda: "CERTIFICATE_VERIFY_FAILED" in daemon.log(), 10, "a certificate error in the log")
        assert status(daemon)["mqtt"]["connected"] is False
        assert daemon.say("Are you happy?").stdout.strip() == "I am very happy to meet you."
    finally:
        broker.stop()
