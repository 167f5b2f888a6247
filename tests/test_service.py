"""The service as a user installs it: the shipped files, `babi config defaults`, `babi service
install` in a clean root checked by systemd-analyze, and the unit's hardening emulated
directive by directive around the real daemon (vosk, pyttsx3, sounddevice, bleak)."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import wave
from collections.abc import Iterator
from pathlib import Path

import pytest

from babi.config import Config, load_config
from tests.conftest import PYTHON, REPO, babi
from tests.voice.support import MODEL, clip

needs_systemd = pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="apt install systemd")
needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="users and mounts need root")
SERVICE_UID = 0
"""The sandboxed daemon runs as root with no capabilities: this host's Python is under /root."""


def test_config_defaults_prints_the_documented_defaults(tmp_path: Path) -> None:
    out = babi("config", "defaults", check=True).stdout
    assert out == (REPO / "config.toml").read_text()
    (tmp_path / "c.toml").write_text(out)
    assert load_config(tmp_path / "c.toml").model_dump() == Config().model_dump()
    assert babi("config", "check", str(tmp_path / "c.toml"), check=True).stdout.strip().endswith(": ok")
    (tmp_path / "bad.toml").write_text("[chat]\ntimeout_s = inf\n")
    bad = babi("config", "check", str(tmp_path / "bad.toml"))
    assert bad.returncode == 1 and f"{tmp_path / 'bad.toml'}:2: chat.timeout_s" in bad.stderr


def clean_root(tmp_path: Path) -> Path:
    """A root like a fresh container's: root, dialout and audio, but no bluetooth group (no BlueZ)."""
    root = tmp_path / "root"
    etc = root / "etc"
    etc.mkdir(parents=True)
    (etc / "passwd").write_text("root:x:0:0:root:/root:/bin/bash\n")
    (etc / "group").write_text("root:x:0:\ndialout:x:20:\naudio:x:29:\n")
    (etc / "shadow").write_text("root:*:19000:0:99999:7:::\n")
    (etc / "gshadow").write_text("root:*::\ndialout:*::\naudio:*::\n")
    return root


def exposure(unit: Path) -> float:
    out = subprocess.run(
        ["systemd-analyze", "security", "--offline=true", str(unit)], capture_output=True, text=True, timeout=60
    ).stdout
    return float(re.search(r"Overall exposure level for \S+: ([0-9.]+)", out).group(1))


@needs_systemd
@needs_root
@pytest.mark.skipif(MODEL is None, reason="the vosk model is not installed")
def test_service_install_in_a_clean_root(tmp_path: Path) -> None:
    root = clean_root(tmp_path)
    result = babi("service", "install", "--root", str(root), "--model-from", str(MODEL), timeout=300)
    assert result.returncode == 0, result.stderr
    assert "no bluetooth group" in result.stdout
    passwd = (root / "etc/passwd").read_text()
    entry = next(line for line in passwd.splitlines() if line.startswith("babi:"))
    _, _, uid, _gid, _, home, shell = entry.split(":")
    assert home == "/var/lib/babi" and shell == "/usr/sbin/nologin"
    groups = {line.split(":")[0]: line.split(":")[3] for line in (root / "etc/group").read_text().splitlines()}
    assert groups["dialout"] == "babi" and groups["audio"] == "babi" and "babi" in groups
    state = root / "var/lib/babi"
    assert (state.stat().st_uid, oct(state.stat().st_mode & 0o777)) == (int(uid), "0o750")
    model = state / "babi" / "models" / MODEL.name
    assert (model / "am" / "final.mdl").is_file() and model.stat().st_uid == int(uid)
    config = root / "etc/babi/config.toml"
    assert config.read_text() == (REPO / "config.toml").read_text()
    unit = root / "etc/systemd/system/babi.service"
    text = unit.read_text()
    assert "SupplementaryGroups=dialout audio\n" in text  # a group the host lacks would stop the unit
    assert f"ExecStart={PYTHON} -m babi run --config /etc/babi/config.toml" in text
    doc = re.search(r"Documentation=file://(\S+)", text).group(1)
    assert Path(doc).read_text() == (REPO / "docs/systemd.md").read_text()
    verify = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0 and verify.stderr == "", verify.stderr  # not even a warning
    assert exposure(unit) <= 2.0
    # The check can fail: a value systemd cannot parse is reported.
    broken = tmp_path / "broken.service"
    broken.write_text(text.replace("ProtectProc=invisible", "ProtectProc=inviisble"))
    bad = subprocess.run(["systemd-analyze", "verify", str(broken)], capture_output=True, text=True, timeout=60)
    assert f"{broken}:" in bad.stderr and "inviisble" in bad.stderr
    again = babi("service", "install", "--root", str(root), "--no-model", timeout=120)
    assert again.returncode == 0 and "kept the existing" in again.stdout and "exists" in again.stdout


@needs_systemd
def test_the_shipped_units_verify_and_the_system_unit_is_hardened(tmp_path: Path) -> None:
    for name in ("babi.service", "babi-user.service"):
        unit = tmp_path / name
        unit.write_text((REPO / "packaging" / name).read_text().replace("/opt/babi/venv/bin/python", PYTHON))
        verify = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=60)
        assert verify.returncode == 0 and verify.stderr == "", f"{name}: {verify.stderr}"
    assert exposure(tmp_path / "babi.service") <= 2.0


def test_user_install_writes_a_user_unit_and_keeps_a_config(tmp_path: Path) -> None:
    from babi import service

    home = tmp_path / "config"
    ran: list[list[str]] = []
    report = service.install_user(config_home=home, run=ran.append)
    unit = (home / "systemd/user/babi.service").read_text()
    assert f"ExecStart={PYTHON} -m babi run --config %E/babi/config.toml" in unit and "User=" not in unit
    assert (home / "babi/config.toml").read_text() == (REPO / "config.toml").read_text()
    assert ran == [[PYTHON, "-m", "babi", "model", "download", "en", "--no-progress"]]
    assert any("systemctl --user" in line for line in report.next)


def test_a_babi_under_home_is_refused(tmp_path: Path) -> None:
    from babi import service

    with pytest.raises(service.ServiceError, match="ProtectHome"):
        service.install_system(service.System(clean_root(tmp_path)), executable="/home/me/venv/bin/python", model=None)


# --- the hardening around the real daemon ---------------------------------------------------

SANDBOX = REPO / "tests" / "support" / "unit_sandbox.py"
needs_sandbox = pytest.mark.skipif(
    os.geteuid() != 0
    or shutil.which("unshare") is None
    or subprocess.run(["/usr/bin/python3", "-c", "import seccomp"], capture_output=True).returncode != 0,
    reason="needs root, unshare and python3-seccomp (apt install python3-seccomp)",
)


def sandboxed(*command: str) -> list[str]:
    return ["unshare", "--mount", "--propagation", "private", "/usr/bin/python3", str(SANDBOX),
            str(REPO / "packaging" / "babi.service"), str(SERVICE_UID), str(SERVICE_UID), "--", *command]  # fmt: skip


@pytest.fixture
def world() -> Iterator[Path]:
    """A directory the service user may use, and no one else's (pytest's tmp_path would do for
    root, but the daemon's user may be another one)."""
    top = Path(tempfile.mkdtemp(prefix="babi-unit-"))
    top.chmod(0o755)
    try:
        yield top
    finally:
        shutil.rmtree(top, ignore_errors=True)


def _own(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    os.chown(path, SERVICE_UID, SERVICE_UID)
    return path


def _wav(path: Path, pcm: bytes) -> Path:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(pcm)
    path.chmod(0o644)
    return path


@needs_sandbox
@pytest.mark.skipif(MODEL is None or shutil.which("espeak-ng") is None, reason="needs the model and espeak-ng")
def test_the_daemon_works_under_the_units_hardening(world: Path) -> None:
    model = world / "model"
    shutil.copytree(MODEL, model)
    home = _own(world / "home")
    run = _own(world / "run")
    state = _own(world / "state")
    played = _own(world / "played")
    player = world / "player"
    player.write_text(f'#!/bin/sh\necho "$1" >> "{played}/list"\n')
    player.chmod(0o755)
    raw = world / "mic.raw"
    raw.write_bytes(clip("open").pcm)
    raw.chmod(0o644)
    (home / ".asoundrc").write_text(
        f'pcm.filemic {{\n type file\n slave.pcm "null"\n file "/dev/null"\n infile "{raw}"\n format "raw"\n}}\n'
    )
    config = world / "config.toml"
    config.write_text(
        f'[speech]\nengine = "pyttsx3"\noutput = "player"\nplayer_command = ["{player}"]\n'
        f'[audio]\nplayer = "aplay"\ncommand = ["{player}"]\n'
        f'[voice]\ninput = "mic"\ndevice = "filemic"\nhalf_duplex = false\n'
        f'[voice.asr]\nmodel_path = "{model}"\n'
    )
    config.chmod(0o644)
    socket = run / "babi.sock"
    env = {**os.environ, "HOME": str(home), "BABI_STATE_DIR": str(state), "TMPDIR": str(state)}
    log = world / "daemon.log"
    with log.open("w") as err:
        daemon = subprocess.Popen(
            sandboxed(PYTHON, "-m", "babi", "-v", "run", "--config", str(config), "--socket", str(socket)),
            stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=REPO,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 90
        while not socket.exists() and time.monotonic() < deadline and daemon.poll() is None:
            time.sleep(0.1)
        assert socket.exists(), log.read_text()
        said = babi("say", "open", "--socket", str(socket), timeout=60)
        assert said.returncode == 0 and said.stdout.strip() == "Hello, I am BaBi.", said.stderr + log.read_text()
        listened = babi(
            "listen", str(_wav(world / "close.wav", clip("close").pcm)), "--json", "--fast",
            "--socket", str(socket), timeout=120,
        )  # fmt: skip
        assert listened.returncode == 0, listened.stderr + log.read_text()
        assert [json.loads(line)["text"] for line in listened.stdout.splitlines()] == ["close"]
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            status = json.loads(babi("status", "--json", "--socket", str(socket)).stdout)
            if status["voice"]["heard"] >= 1:
                break
            time.sleep(0.5)
        assert status["voice"]["error"] is None and status["voice"]["heard"] >= 1, status["voice"]
        assert (played / "list").read_text().count(".wav") >= 1  # pyttsx3 rendered speech for the player
    finally:
        daemon.send_signal(signal.SIGTERM)
        try:
            daemon.wait(30)
        except subprocess.TimeoutExpired:
            daemon.kill()
            daemon.wait()
            raise AssertionError(f"the daemon did not end on SIGTERM:\n{log.read_text()[-3000:]}") from None
    text = log.read_text()
    assert daemon.returncode == 128 + signal.SIGTERM, text
    assert "Traceback" not in text and "Operation not permitted" not in text


@needs_sandbox
def test_bleak_under_the_units_hardening_reports_the_missing_bus(world: Path) -> None:
    config = world / "ble.toml"
    config.write_text('[transport]\nkind = "ble"\n[transport.ble]\nname = "HMSoft"\n[speech]\nengine = "null"\n')
    config.chmod(0o644)
    out = subprocess.run(
        sandboxed(PYTHON, "-m", "babi", "doctor", "--json", "--config", str(config)),
        capture_output=True, text=True, cwd=REPO, timeout=120,
        env={**os.environ, "HOME": str(world), "DBUS_SYSTEM_BUS_ADDRESS": f"unix:path={world}/no-bus"},
    )  # fmt: skip
    found = {f["part"]: f for f in json.loads(out.stdout)}
    assert "D-Bus" in found["body"]["detail"] and "the check itself failed" not in found["body"]["detail"]
