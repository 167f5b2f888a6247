"""A real mosquitto broker for the tests: loopback, a free port, a password file.

Started and stopped by the tests themselves (no system service), so a test can kill it
mid-dance and start it again on the same port.
"""

from __future__ import annotations

import contextlib
import getpass
import os
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pytest

MOSQUITTO = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if Path("/usr/sbin/mosquitto").exists() else None)
MOSQUITTO_PUB = shutil.which("mosquitto_pub")
MOSQUITTO_SUB = shutil.which("mosquitto_sub")
MOSQUITTO_PASSWD = shutil.which("mosquitto_passwd")

needs_mosquitto = pytest.mark.skipif(
    not (MOSQUITTO and MOSQUITTO_PUB and MOSQUITTO_SUB and MOSQUITTO_PASSWD)
    and not os.environ.get("BABI_REQUIRE_MQTT"),
    reason="mosquitto is not installed (apt install mosquitto mosquitto-clients)",
)

USER = "babi"
PASSWORD = "s3cret-for-tests"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Broker:
    directory: Path
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen[bytes] | None = None
    tls: dict[str, Path] | None = None
    """ca, cert, key: a TLS listener instead of plain TCP."""

    def __post_init__(self) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        self.passwords = self.directory / "passwd"
        if not self.passwords.exists():
            subprocess.run([MOSQUITTO_PASSWD, "-b", "-c", str(self.passwords), USER, PASSWORD], check=True)
            self.passwords.chmod(0o600)
        self.log = self.directory / "mosquitto.log"
        lines = [
            f"listener {self.port} 127.0.0.1",
            "allow_anonymous false",
            f"password_file {self.passwords}",
            "persistence false",
            # Started as root, mosquitto would switch to the user "mosquitto", who cannot
            # read the test's files; as anyone else this line does nothing.
            f"user {getpass.getuser()}",
            "log_type all",
            f"log_dest file {self.log}",
        ]
        if self.tls:
            lines += [f"cafile {self.tls['ca']}", f"certfile {self.tls['cert']}", f"keyfile {self.tls['key']}"]
        self.conf = self.directory / "mosquitto.conf"
        self.conf.write_text("\n".join(lines) + "\n")

    def start(self, wait: float = 10.0) -> None:
        assert MOSQUITTO is not None
        self.proc = subprocess.Popen(
            [MOSQUITTO, "-c", str(self.conf)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                raise AssertionError(f"mosquitto exited with {self.proc.returncode}: {err}\n{self.log_text()}")
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                return
            time.sleep(0.05)
        raise AssertionError(f"mosquitto did not listen on {self.port} within {wait} s")

    def kill(self) -> None:
        """SIGKILL: the broker vanishes as a crash or a pulled cable would make it."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)
        self.proc = None

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def log_text(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def auth(self) -> list[str]:
        args = ["-h", "127.0.0.1", "-p", str(self.port), "-u", USER, "-P", PASSWORD]
        if self.tls:
            args += ["--cafile", str(self.tls["ca"])]
        return args

    def publish(self, topic: str, payload: str | None, *extra: str) -> None:
        """mosquitto_pub; payload None sends a zero-length message (clears a retained one)."""
        assert MOSQUITTO_PUB is not None
        body = ["-n"] if payload is None else ["-m", payload]
        subprocess.run([MOSQUITTO_PUB, *self.auth(), "-t", topic, *body, *extra], check=True, timeout=10)

    def subscribe(
        self, topics: Sequence[str], *, count: int | None = None, wait_s: float = 3.0
    ) -> list[tuple[str, str]]:
        """(topic, payload) of what arrives on `topics` within `wait_s` (retained first),
        or the first `count` messages."""
        assert MOSQUITTO_SUB is not None
        args = [MOSQUITTO_SUB, *self.auth(), "-v", "-W", str(max(1, round(wait_s)))]
        for topic in topics:
            args += ["-t", topic]
        if count is not None:
            args += ["-C", str(count)]
        out = subprocess.run(args, capture_output=True, text=True, timeout=wait_s + 10).stdout
        messages = []
        for line in out.splitlines():
            topic, _, payload = line.partition(" ")
            messages.append((topic, payload))
        return messages


class Subscriber:
    """mosquitto_sub in the background, for what arrives while the test acts."""

    def __init__(self, broker: Broker, topics: Sequence[str], out: Path) -> None:
        assert MOSQUITTO_SUB is not None
        args = [MOSQUITTO_SUB, *broker.auth(), "-v"]
        for topic in topics:
            args += ["-t", topic]
        self.out = out
        self._file = out.open("w")
        self.proc = subprocess.Popen(args, stdout=self._file, stderr=subprocess.DEVNULL, text=True)

    def messages(self) -> list[tuple[str, str]]:
        lines = self.out.read_text().splitlines()
        return [(t, p) for t, _, p in (line.partition(" ") for line in lines)]

    def wait_for(self, predicate, timeout: float = 10.0) -> list[tuple[str, str]]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            got = self.messages()
            if predicate(got):
                return got
            time.sleep(0.05)
        raise AssertionError(f"not seen within {timeout} s; got {self.messages()[-20:]}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._file.close()


def make_certificates(directory: Path) -> dict[str, Path]:
    """A throwaway CA and a server certificate for 127.0.0.1, made with the openssl CLI."""
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("openssl is not installed")
    directory.mkdir(parents=True, exist_ok=True)
    ca_key, ca, key, csr, cert = (directory / n for n in ("ca.key", "ca.crt", "server.key", "server.csr", "server.crt"))
    ext = directory / "san.cnf"
    ext.write_text("subjectAltName = IP:127.0.0.1, DNS:localhost\n")

    def run(*args: str) -> None:
        subprocess.run([openssl, *args], check=True, capture_output=True, timeout=60)

    run(
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        str(ca_key),
        "-out",
        str(ca),
        "-days",
        "2",
        "-subj",
        "/CN=babi test CA",
    )
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(csr), "-subj", "/CN=127.0.0.1")
    run(
        "x509",
        "-req",
        "-in",
        str(csr),
        "-CA",
        str(ca),
        "-CAkey",
        str(ca_key),
        "-CAcreateserial",
        "-out",
        str(cert),
        "-days",
        "2",
        "-extfile",
        str(ext),
    )
    return {"ca": ca, "cert": cert, "key": key}
