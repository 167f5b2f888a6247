"""Shared test bench: the emulator on a real pseudo-terminal and the daemon as a subprocess."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

PYTHON = sys.executable
REPO = Path(__file__).resolve().parent.parent


@dataclass
class EmulatorProcess:
    proc: subprocess.Popen[str]
    pty: str
    log: Path

    def records(self) -> list[dict]:
        if not self.log.exists():
            return []
        return [json.loads(line) for line in self.log.read_text().splitlines() if line.strip()]

    def frames(self) -> list[dict]:
        return [r for r in self.records() if "code" in r]

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        return self.proc.stderr.read() if self.proc.stderr else ""


def start_emulator(log: Path, *extra: str) -> EmulatorProcess:
    proc = subprocess.Popen(
        [PYTHON, "-m", "firmware_emulator", "--pty", "--log", str(log), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline().strip()
    assert first.startswith("pty: "), (
        f"emulator said {first!r}; stderr: {proc.stderr.read() if proc.poll() is not None else ''}"
    )
    return EmulatorProcess(proc=proc, pty=first.removeprefix("pty: "), log=log)


@pytest.fixture(autouse=True)
def _private_design_store(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """No test reads or writes the user's own design store (~/.local/share/babi/designs):
    one test's saved design must not change what another, or the user, sees."""
    monkeypatch.setenv("BABI_DESIGN_DIR", str(tmp_path_factory.mktemp("designs")))


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[EmulatorProcess]:
    emu = start_emulator(tmp_path / "frames.jsonl")
    try:
        yield emu
    finally:
        emu.stop()


def babi(
    *args: str, env: dict[str, str] | None = None, timeout: float = 60, check: bool = False, input: str | None = None
) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        [PYTHON, "-m", "babi", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
        cwd=REPO,
        input=input,
    )
    if check:
        assert result.returncode == 0, f"babi {' '.join(args)} -> {result.returncode}\n{result.stdout}\n{result.stderr}"
    return result


@dataclass
class DaemonProcess:
    proc: subprocess.Popen[str]
    socket: Path
    log_path: Path
    env: dict[str, str] = field(default_factory=dict)

    def say(self, text: str, *extra: str) -> subprocess.CompletedProcess[str]:
        return babi("say", text, "--socket", str(self.socket), *extra, env=self.env)

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.log_path.read_text()

    def log(self) -> str:
        return self.log_path.read_text()


def start_daemon(
    tmp_path: Path,
    *args: str,
    config: str = "",
    env: dict[str, str] | None = None,
    wait: float = 30,
    wait_connected: bool = True,
    preexec_fn: Callable[[], None] | None = None,
) -> DaemonProcess:
    """`babi run` with `config` as its config file; speech and audio are silenced unless it sets them."""
    socket = tmp_path / "babi.sock"
    config_path = tmp_path / "config.toml"
    header = ("" if "[speech]" in config else '[speech]\nengine = "null"\n') + (
        "" if "[audio]" in config else '[audio]\nplayer = "null"\n'
    )
    config_path.write_text(header + config)
    log_path = tmp_path / "daemon.log"
    env = {**os.environ, "BABI_STATE_DIR": str(tmp_path / "state"), **(env or {})}
    proc = subprocess.Popen(
        [PYTHON, "-m", "babi", "-v", "run", "--config", str(config_path), "--socket", str(socket), *args],
        stdout=subprocess.DEVNULL,
        stderr=log_path.open("w"),
        text=True,
        cwd=REPO,
        env=env,
        preexec_fn=preexec_fn,
    )
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"daemon exited with {proc.returncode}:\n{log_path.read_text()}")
        if socket.exists():
            status = babi("status", "--json", "--socket", str(socket), env=env)
            if status.returncode == 0 and (
                not wait_connected or json.loads(status.stdout)["body"]["link"]["state"] == "connected"
            ):
                return DaemonProcess(proc=proc, socket=socket, log_path=log_path, env=env)
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"daemon did not get ready in {wait} s:\n{log_path.read_text()}")


@pytest.fixture
def daemon_factory(tmp_path: Path) -> Iterator:
    started: list[DaemonProcess] = []

    def factory(*args: str, **kwargs) -> DaemonProcess:
        d = start_daemon(tmp_path, *args, **kwargs)
        started.append(d)
        return d

    yield factory
    for d in started:
        d.stop()
