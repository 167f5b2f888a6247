"""Serve the emulator on a pseudo-terminal in real time, like a chip on a serial port.

The host opens the slave side (``/dev/pts/N``, or the ``--link`` name) with its ordinary
serial transport, so the real serial code path is exercised end to end. The emulator
keeps its own descriptor on the slave open: without it, reads on the master fail with EIO
whenever the client has the port closed (FIELD-NOTES). Bytes are timestamped with the
clock the moment they are read; a timer advances the physics between reads so the
watchdog fires on time even when nothing arrives.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import time
import tty
from collections.abc import Callable
from pathlib import Path

from babi.errors import ConfigError
from firmware_emulator.emulator import Emulator

log = logging.getLogger(__name__)

Clock = Callable[[], float]


class PtyServer:
    """One pty with the emulator behind it; ``async with PtyServer(emu) as server``."""

    def __init__(
        self,
        emulator: Emulator,
        *,
        link: str | os.PathLike[str] | None = None,
        tick_s: float = 0.01,
        clock: Clock = time.monotonic,
    ) -> None:
        self.emulator = emulator
        self.link = Path(link) if link is not None else None
        self.tick_s = tick_s
        self.clock = clock
        self.path: str | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._ticker: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._linked = False

    async def start(self) -> str:
        """Open the pty and start serving; returns the slave's path."""
        lag = self.clock() - self.emulator.time
        if lag > 1.0 or lag < -1.0:
            raise ConfigError(
                f"emulator clock is {lag:+.1f} s off the server clock; create it with "
                f"Emulator(start_time=time.monotonic()) for real-time serving"
            )
        self._loop = asyncio.get_running_loop()
        master, slave = os.openpty()
        self._master, self._slave = master, slave
        try:
            tty.setraw(master)
            tty.setraw(slave)
            os.set_blocking(master, False)
            self.path = os.ttyname(slave)
            if self.link is not None:
                self._make_link(self.path)
            self._loop.add_reader(master, self._on_readable)
        except BaseException:
            self._close_fds()
            raise
        self._ticker = asyncio.create_task(self._tick(), name="emulator-physics")
        log.info("emulator serving on %s%s", self.path, f" ({self.link})" if self.link else "")
        return self.path

    def _make_link(self, target: str) -> None:
        assert self.link is not None
        if self.link.is_symlink():
            self.link.unlink()
        elif self.link.exists():
            raise ConfigError(f"--link {str(self.link)!r} exists and is not a symlink; refusing to replace it")
        try:
            self.link.symlink_to(target)
        except OSError as exc:
            raise ConfigError(f"cannot create link {str(self.link)!r} -> {target}: {exc.strerror}") from None
        self._linked = True

    def _on_readable(self) -> None:
        assert self._master is not None
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        except OSError as exc:
            log.warning("pty read failed: %s", exc)
            return
        if data:
            self.emulator.feed(data, self.clock())

    async def _tick(self) -> None:
        while True:
            self.emulator.advance(self.clock())
            await asyncio.sleep(self.tick_s)

    async def close(self) -> None:
        """Stop serving; the emulator is left at the close time. Safe to call twice."""
        if self._ticker is not None:
            self._ticker.cancel()
            await asyncio.wait({self._ticker})
            self._ticker = None
        if self._master is not None and self._loop is not None:
            self._loop.remove_reader(self._master)
            self._on_readable_drain()
        self.emulator.flush(self.clock())
        if self._linked and self.link is not None:
            with contextlib.suppress(OSError):
                if self.link.is_symlink() and os.readlink(self.link) == self.path:
                    self.link.unlink()
            self._linked = False
        self._close_fds()

    def _on_readable_drain(self) -> None:
        """Read what is still queued so bytes written just before the stop are logged."""
        for _ in range(64):
            assert self._master is not None
            try:
                data = os.read(self._master, 4096)
            except OSError:
                return
            if not data:
                return
            self.emulator.feed(data, self.clock())

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None

    async def __aenter__(self) -> PtyServer:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


async def serve_pty(
    emulator: Emulator,
    *,
    link: str | os.PathLike[str] | None = None,
    ready: Callable[[str], None] | None = None,
    stop: asyncio.Event | None = None,
    clock: Clock = time.monotonic,
) -> None:
    """Serve until `stop` is set (or the task is cancelled); `ready(path)` is called once
    the pty exists, before any byte can arrive."""
    stop = stop or asyncio.Event()
    async with PtyServer(emulator, link=link, clock=clock) as server:
        assert server.path is not None
        if ready is not None:
            ready(server.path)
        await stop.wait()
