"""The daemon's process life as users and hostile local users meet it: signals, a second start,
socket paths, the runtime directory, a flood of idle connections. All as subprocesses, the
body on the emulator's real pty."""

from __future__ import annotations

import json
import os
import resource
import signal
import socket as socketlib
import subprocess
import threading
import time
from pathlib import Path

import pytest

from tests.conftest import PYTHON, REPO, babi, start_daemon, start_emulator

OTHER_UID = 65534


def _fake_player(tmp_path: Path) -> tuple[Path, Path]:
    """A stand-in for aplay that logs its pid and plays for 30 s, so a cut is visible."""
    pids = tmp_path / "player.pids"
    script = tmp_path / "fake-aplay"
    script.write_text(f'#!/bin/sh\necho $$ >> "{pids}"\nexec sleep 30\n')
    script.chmod(0o755)
    return script, pids


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in status


def _wait_for(predicate, timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGQUIT, signal.SIGINT, signal.SIGTERM, signal.SIGUSR1])
def test_every_terminating_signal_stops_the_motors_cuts_speech_and_removes_the_socket(
    sig: signal.Signals, emulator, tmp_path: Path
) -> None:
    player, pids = _fake_player(tmp_path)
    config = (
        f'[speech]\nengine = "pyttsx3"\noutput = "player"\nplayer_command = ["{player}"]\n'
        f'[audio]\nplayer = "aplay"\ncommand = ["{player}"]\n'
    )
    daemon = start_daemon(tmp_path, "--port", emulator.pty, config=config)
    try:
        assert daemon.say("dance").returncode == 0
        assert _wait_for(lambda: pids.exists() and len(pids.read_text().split()) >= 2, 10), "music and speech play"
        time.sleep(0.5)
        assert emulator.frames()[-1]["code"] != "00000+", "the body is dancing"
        daemon.proc.send_signal(sig)
        daemon.proc.wait(15)
    finally:
        log = daemon.stop()
    assert daemon.proc.returncode == 128 + sig, log
    assert _wait_for(lambda: emulator.frames()[-1]["code"] == "00000+", 1.0), emulator.frames()[-3:]
    assert not daemon.socket.exists()
    players = [int(p) for p in pids.read_text().split()]
    assert _wait_for(lambda: not any(_alive(p) for p in players), 2.0), "speech and music were cut"
    assert f"{sig.name}: shutting down" in log and "Traceback" not in log


def test_a_second_daemon_touches_neither_the_socket_nor_the_body(emulator, daemon_factory, tmp_path: Path) -> None:
    first = daemon_factory("--port", emulator.pty)
    before = os.lstat(first.socket)
    other_body = start_emulator(tmp_path / "other-body.jsonl")
    try:
        assert first.say("dance").returncode == 0
        second = babi(
            "run", "--config", str(tmp_path / "config.toml"), "--socket", str(first.socket), "--port", other_body.pty
        )
        time.sleep(0.3)
        assert other_body.frames() == [], "the second daemon opened its body"
    finally:
        other_body.stop()
    assert second.returncode == 1
    assert "already running" in second.stderr and f"pid {first.proc.pid}" in second.stderr
    assert "babi stop" not in second.stderr and "Traceback" not in second.stderr
    after = os.lstat(first.socket)
    assert (after.st_dev, after.st_ino) == (before.st_dev, before.st_ino)
    status = json.loads(babi("status", "--json", "--socket", str(first.socket)).stdout)
    assert status["body"]["motion"] == "dance" and status["pid"] == first.proc.pid


def _one_line_error(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("babi: "), result.stderr
    return lines[0]


def test_socket_paths_that_cannot_work_are_one_line_errors(tmp_path: Path) -> None:
    config = tmp_path / "c.toml"
    config.write_text('[speech]\nengine = "null"\n')
    long = tmp_path / ("x" * 120 + ".sock")
    assert "at most 107 bytes" in _one_line_error(babi("run", "--config", str(config), "--socket", str(long)))
    assert "at most 107 bytes" in _one_line_error(babi("status", "--socket", str(long)))
    plain = tmp_path / "plain"
    plain.write_text("mine")
    under = plain / "babi.sock"
    assert "is a file, not a directory" in _one_line_error(babi("run", "--config", str(config), "--socket", str(under)))
    assert "is not a socket" in _one_line_error(babi("run", "--config", str(config), "--socket", str(plain)))
    assert plain.read_text() == "mine"
    assert "not a socket" in _one_line_error(babi("say", "hi", "--socket", str(plain)))


def test_a_full_backlog_is_a_one_line_error_after_the_timeout(tmp_path: Path) -> None:
    path = tmp_path / "stuck.sock"
    with socketlib.socket(socketlib.AF_UNIX) as stuck:
        stuck.bind(str(path))
        stuck.listen(0)  # never accepts: a hung daemon
        fillers = []
        for _ in range(8):
            s = socketlib.socket(socketlib.AF_UNIX)
            s.setblocking(False)
            try:
                s.connect(str(path))
            except BlockingIOError:
                s.close()
                break
            fillers.append(s)
        start = time.monotonic()
        line = _one_line_error(babi("status", "--socket", str(path), "--timeout", "1"))
        assert "not accepting connections" in line and time.monotonic() - start < 10
        for s in fillers:
            s.close()


def test_timeout_zero_and_a_closed_pipe_give_no_traceback(daemon_factory) -> None:
    result = babi("say", "open", "--timeout", "0")
    assert result.returncode == 2 and "positive number of seconds" in result.stderr and "Traceback" not in result.stderr
    daemon = daemon_factory()
    read_end, write_end = os.pipe()
    os.close(read_end)  # `| head -1` that has already gone
    proc = subprocess.run(
        [PYTHON, "-m", "babi", "status", "--socket", str(daemon.socket)],
        stdout=write_end,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        timeout=30,
    )
    os.close(write_end)
    assert proc.stderr == "" and proc.returncode == 0


def _hostile_fallback(tmp_path: Path) -> Path:
    """What another local user does: make /tmp/babi-$UID first, 0777 and theirs."""
    directory = tmp_path / f"babi-{os.geteuid()}"
    directory.mkdir()
    directory.chmod(0o777)
    os.chown(directory, OTHER_UID, OTHER_UID)
    return directory


def _clean_env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("BABI_SOCKET", "XDG_RUNTIME_DIR", "RUNTIME_DIRECTORY")}
    return {**env, "TMPDIR": str(tmp_path)}


@pytest.mark.skipif(os.geteuid() != 0, reason="playing another user needs root")
def test_a_fallback_directory_made_by_another_user_is_refused_by_daemon_and_client(tmp_path: Path) -> None:
    directory = _hostile_fallback(tmp_path)
    env = _clean_env(tmp_path)
    config = tmp_path / "c.toml"
    config.write_text('[speech]\nengine = "null"\n')
    run = subprocess.run(
        [PYTHON, "-m", "babi", "run", "--config", str(config)],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        timeout=60,
    )
    assert run.returncode == 1 and "refusing to put the control socket" in run.stderr and "rm -r" in run.stderr
    assert not (directory / "babi.sock").exists()
    # The attacker listens there instead; the victim's `babi say` must send nothing to it.
    heard = bytearray()
    with socketlib.socket(socketlib.AF_UNIX) as trap:
        trap.bind(str(directory / "babi.sock"))
        os.chown(directory / "babi.sock", OTHER_UID, OTHER_UID)
        trap.listen()
        trap.settimeout(5)

        def listen() -> None:
            try:
                conn, _ = trap.accept()
            except OSError:
                return
            with conn:
                conn.settimeout(2)
                try:
                    heard.extend(conn.recv(4096))
                except OSError:
                    pass

        thread = threading.Thread(target=listen)
        thread.start()
        say = subprocess.run(
            [PYTHON, "-m", "babi", "say", "my", "pin", "is", "1234"],
            capture_output=True,
            text=True,
            env=env,
            cwd=REPO,
            timeout=30,
        )
        trap.close()
        thread.join(10)
    assert say.returncode == 1 and "refusing to talk" in say.stderr
    assert b"1234" not in heard and heard == b""


def test_400_idle_connections_with_256_file_descriptors(tmp_path: Path) -> None:
    def low_fd_limit() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (256, 256))

    daemon = start_daemon(
        tmp_path, config="[daemon]\nidle_timeout_s = 2.0\nmax_connections = 32\n", preexec_fn=low_fd_limit
    )
    held: list[socketlib.socket] = []
    try:
        for _ in range(400):
            s = socketlib.socket(socketlib.AF_UNIX)
            s.setblocking(False)
            try:
                s.connect(str(daemon.socket))
            except BlockingIOError:
                s.close()
                continue
            held.append(s)
        time.sleep(4)  # past the idle timeout
        busy = 0
        for s in held:
            try:
                data = s.recv(4096)
            except BlockingIOError:
                continue
            except OSError:
                continue
            if b"busy" in data:
                busy += 1
        assert busy > 0
        result = daemon.say("open")
        assert result.returncode == 0 and result.stdout.strip() == "Hello, I am BaBi."
    finally:
        for s in held:
            s.close()
        log = daemon.stop()
    assert "Traceback" not in log
    assert len(log.splitlines()) < 80, f"{len(log.splitlines())} log lines"
    assert len(log) < 20_000


def test_a_missing_aplay_is_one_warning_naming_speech_and_motion_audio(tmp_path: Path) -> None:
    empty = tmp_path / "bin"
    empty.mkdir()
    daemon = start_daemon(
        tmp_path,
        config='[speech]\nengine = "pyttsx3"\noutput = "player"\n[audio]\nplayer = "aplay"\n[web]\nenabled = false\n',
        env={"PATH": str(empty)},  # a host without alsa-utils
    )
    try:
        assert daemon.say("dance").returncode == 0
        assert daemon.say("tell me a joke").returncode == 0
        time.sleep(1.0)
    finally:
        log = daemon.stop()
    lines = [line for line in log.splitlines() if "not found on PATH" in line]
    assert len(lines) == 1, lines
    assert " WARNING " in lines[0] and "speech and motion audio (sing, dance) are silent" in lines[0]
    assert " ERROR " not in log and "Traceback" not in log
