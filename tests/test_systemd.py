"""The daemon speaks systemd's notify protocol to a datagram socket the test owns."""

from __future__ import annotations

import os
import re
import signal
import socket
import time
from pathlib import Path

from tests.conftest import start_daemon


def test_ready_watchdog_and_stopping(tmp_path: Path) -> None:
    notify_path = tmp_path / "notify.sock"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    server.bind(str(notify_path))
    server.settimeout(10)
    try:
        daemon = start_daemon(tmp_path, env={"NOTIFY_SOCKET": str(notify_path), "WATCHDOG_USEC": "400000"})
        messages: list[str] = []
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and sum(m == "WATCHDOG=1" for m in messages) < 3:
            messages.append(server.recv(4096).decode())
        assert messages[0].startswith("READY=1")
        watchdogs = [m for m in messages if m == "WATCHDOG=1"]
        assert len(watchdogs) >= 3
        daemon.stop()
        tail = []
        while True:
            try:
                tail.append(server.recv(4096).decode())
            except TimeoutError:
                break
            if tail[-1] == "STOPPING=1":
                break
        assert tail[-1] == "STOPPING=1"
        assert daemon.proc.returncode == 128 + signal.SIGTERM
    finally:
        server.close()


def test_unit_file_has_the_service_contract() -> None:
    unit = (Path(__file__).parent.parent / "packaging" / "babi.service").read_text()
    for line in (
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "RuntimeDirectory=babi",
        "NoNewPrivileges=yes",
        "ProtectSystem=strict",
        "ProtectHome=yes",
        "User=babi",
    ):
        assert line in unit
    assert "dialout" in unit and "bluetooth" in unit and "audio" in unit


def test_under_journald_lines_carry_a_priority_and_no_timestamp(tmp_path: Path) -> None:
    log = tmp_path / "daemon.log"
    log.write_text("")  # the stream systemd would connect: JOURNAL_STREAM names its device and inode
    st = os.stat(log)
    daemon = start_daemon(tmp_path, env={"JOURNAL_STREAM": f"{st.st_dev}:{st.st_ino}"})
    daemon.say("open")
    lines = daemon.stop().splitlines()
    assert lines and all(re.match(r"<[2-7]>[\w.]+: ", line) for line in lines), lines[:5]
    assert any(line.startswith("<6>babi.daemon: babi ") and " ready: " in line for line in lines)
    assert not any(re.search(r"\d{4}-\d\d-\d\d \d\d:\d\d", line) for line in lines)
