"""systemd's notify protocol: READY=1, WATCHDOG=1 and STOPPING=1 datagrams to $NOTIFY_SOCKET.

With ``Type=notify`` systemd waits for READY=1 before it counts the service as started, and
with ``WatchdogSec=`` it restarts a daemon whose loop stops sending WATCHDOG=1. Pinging from
an event-loop task (not a thread) means a blocked loop really does get restarted.
"""

from __future__ import annotations

import asyncio
import logging
import os
import socket

log = logging.getLogger(__name__)


class SystemdNotifier:
    def __init__(self, env: dict[str, str] | None = None) -> None:
        env = dict(os.environ) if env is None else env
        self.address = env.get("NOTIFY_SOCKET", "")
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        self.watchdog_s = int(usec) / 1e6 if usec.isdigit() and (not pid or pid == str(os.getpid())) else 0.0
        self._sock: socket.socket | None = None
        self._task: asyncio.Task[None] | None = None

    @property
    def enabled(self) -> bool:
        return bool(self.address)

    def notify(self, message: str) -> None:
        if not self.address:
            return
        address = self.address
        if address.startswith("@"):
            address = "\0" + address[1:]
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.sendto(message.encode(), address)
        except OSError as exc:
            log.warning("cannot notify systemd (%s): %s", self.address, exc)

    async def ready(self, status: str = "") -> None:
        self.notify("READY=1" + (f"\nSTATUS={status}" if status else ""))
        if self.watchdog_s > 0 and self._task is None:
            self._task = asyncio.create_task(self._watchdog(), name="babi-watchdog")

    async def stopping(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.wait({self._task})
            self._task = None
        self.notify("STOPPING=1")
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    async def _watchdog(self) -> None:
        interval = self.watchdog_s / 2
        while True:
            self.notify("WATCHDOG=1")
            await asyncio.sleep(interval)
