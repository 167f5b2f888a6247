"""Wyoming peers for the tests, each a real server process on a free loopback port.

`babi serve asr|tts` (babi's own servers), `plain_servers.py` (servers built only from
the `wyoming` package's classes, with vosk and espeak-ng used directly, as a third party
would write them) and the real `wyoming-openwakeword` from PyPI in its own venv.
"""

from __future__ import annotations

import os
import selectors
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tests.mqtt.broker import free_port

REPO = Path(__file__).resolve().parents[2]
OPENWAKEWORD_VENV = Path(os.environ.get("BABI_OPENWAKEWORD_VENV", REPO / ".venv-openwakeword"))


@dataclass
class Service:
    args: list[str]
    ready: str
    """A line on stdout or stderr that says it listens."""
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen[bytes] | None = None
    output: list[str] = field(default_factory=list)

    @property
    def uri(self) -> str:
        return f"tcp://127.0.0.1:{self.port}"

    def start(self, wait: float = 60.0) -> Service:
        args = [a.replace("{uri}", self.uri) for a in self.args]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=REPO)
        assert self.proc.stdout is not None
        os.set_blocking(self.proc.stdout.fileno(), False)
        selector = selectors.DefaultSelector()
        selector.register(self.proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + wait
        buffer = b""
        try:
            while time.monotonic() < deadline:
                if not selector.select(timeout=0.1):
                    if self.proc.poll() is not None:
                        break
                    continue
                data = self.proc.stdout.read() or b""
                if not data and self.proc.poll() is not None:
                    break
                buffer += data
                self.output = buffer.decode(errors="replace").splitlines()
                if any(self.ready in line for line in self.output):
                    self._wait_listening(deadline)
                    return self
        finally:
            selector.close()
        self.kill()
        raise AssertionError(f"{' '.join(args)} did not get ready in {wait} s:\n" + "\n".join(self.output[-30:]))

    def _wait_listening(self, deadline: float) -> None:
        """Some servers say they are ready a moment before they listen (openWakeWord)."""
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    return
            except OSError:
                time.sleep(0.05)
        raise AssertionError(f"{self.args[0]} said it was ready but does not listen on {self.port}")

    def kill(self) -> None:
        """SIGKILL: the service dies as a crash or a pulled cable would end it."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def babi_serve(service: str) -> Service:
    return Service([sys.executable, "-m", "babi", "serve", service, "--uri", "{uri}"], ready="listening on")


def plain(service: str, *extra: str) -> Service:
    return Service(
        [sys.executable, "-m", "tests.wyoming.plain_servers", service, "--uri", "{uri}", *extra], ready="ready"
    )


def openwakeword() -> Service:
    python = OPENWAKEWORD_VENV / "bin" / "python"
    return Service([str(python), "-m", "wyoming_openwakeword", "--uri", "{uri}", "--debug"], ready="Ready")


def ensure_openwakeword_venv() -> Path:
    """wyoming-openwakeword only runs with NumPy 1.x and pins wyoming 1.2.0, so it lives in
    its own venv; scripts/test prepares it, and this makes it where that was not run."""
    python = OPENWAKEWORD_VENV / "bin" / "python"
    if python.exists():
        return python
    subprocess.run([sys.executable, "-m", "venv", str(OPENWAKEWORD_VENV)], check=True, timeout=120)
    subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "numpy<2", "wyoming-openwakeword==1.8.2"], check=True, timeout=600
    )
    return python
