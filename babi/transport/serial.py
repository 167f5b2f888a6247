"""The serial line to the chip (USB adapter, HC-05 over rfcomm, or the emulator's pty)."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import select

import serial
import serial_asyncio

from babi.config import SerialConfig
from babi.errors import LinkLostError, TransportError
from babi.protocol import MotorCode
from babi.transport import LostCallback, ensure_code

log = logging.getLogger(__name__)

HANGUP_POLL_S = 0.1


class SerialTransport:
    def __init__(self, config: SerialConfig | str) -> None:
        self.config = SerialConfig(port=config) if isinstance(config, str) else config
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._watch: asyncio.Task[None] | None = None
        self._lost: LostCallback | None = None
        self._closing = False

    @property
    def name(self) -> str:
        return f"serial:{self.config.port}"

    @property
    def is_connected(self) -> bool:
        return self._writer is not None and not self._writer.is_closing()

    async def open(self) -> None:
        await self.close()
        self._closing = False
        try:
            async with asyncio.timeout(self.config.open_timeout_s):
                self._reader, self._writer = await serial_asyncio.open_serial_connection(
                    url=self.config.port,
                    baudrate=self.config.baudrate,
                    bytesize=serial.EIGHTBITS,
                    parity=serial.PARITY_NONE,
                    stopbits=serial.STOPBITS_ONE,
                )
        except (serial.SerialException, OSError, TimeoutError) as exc:
            raise TransportError(_explain_open_error(self.config.port, exc)) from None
        self._watch = asyncio.create_task(self._watch_reads(), name=f"babi-serial-watch-{self.config.port}")

    async def send(self, code: MotorCode) -> None:
        data = ensure_code(code)
        writer = self._writer
        if writer is None or writer.is_closing():
            raise LinkLostError(f"serial port {self.config.port} is not open")
        try:
            writer.write(data)
            await writer.drain()
        except (serial.SerialException, OSError, ConnectionError) as exc:
            self._mark_lost(exc)
            raise LinkLostError(f"serial port {self.config.port}: write failed: {exc}") from None
        if writer.is_closing():
            # pyserial-asyncio reports a failed write by closing the transport, not by raising.
            error = LinkLostError(f"serial port {self.config.port}: write failed (device gone)")
            self._mark_lost(error)
            raise error

    async def close(self) -> None:
        self._closing = True
        if self._watch is not None:
            self._watch.cancel()
            await asyncio.wait({self._watch})
            self._watch = None
        if self._writer is not None:
            with contextlib.suppress(Exception):
                self._writer.close()
            self._writer = None
            self._reader = None

    def set_lost_callback(self, callback: LostCallback | None) -> None:
        self._lost = callback

    async def _watch_reads(self) -> None:
        """Read (and drop) what the chip says back; EOF, a read error or a hang-up on the
        device is a lost link, seen while idle too, not only at the next write."""
        assert self._reader is not None
        error: BaseException | None = None
        reads = asyncio.ensure_future(self._read_until_eof())
        hangup = asyncio.ensure_future(self._poll_hangup())
        try:
            done, _ = await asyncio.wait({reads, hangup}, return_when=asyncio.FIRST_COMPLETED)
            error = next(iter(done)).exception()
        finally:
            for task in (reads, hangup):
                task.cancel()
            await asyncio.gather(reads, hangup, return_exceptions=True)
        if not self._closing:
            self._mark_lost(error or LinkLostError(f"serial port {self.config.port} went away"))

    async def _read_until_eof(self) -> None:
        assert self._reader is not None
        while data := await self._reader.read(256):
            log.debug("chip says %r", data)

    async def _poll_hangup(self) -> None:
        """A pulled USB adapter or a closed pty sets POLLHUP/POLLERR on the fd."""
        transport = self._writer.transport if self._writer is not None else None
        device = getattr(transport, "serial", None)
        fd = getattr(device, "fd", None)
        if not isinstance(fd, int):
            await asyncio.Event().wait()
            return
        poller = select.poll()
        poller.register(fd, select.POLLHUP | select.POLLERR | select.POLLNVAL)
        while True:
            if poller.poll(0):
                raise LinkLostError(f"serial port {self.config.port} hung up (device gone)")
            await asyncio.sleep(HANGUP_POLL_S)

    def _mark_lost(self, exc: BaseException | None) -> None:
        if self._writer is None:
            return
        with contextlib.suppress(Exception):
            self._writer.close()
        self._writer = None
        log.warning("serial link %s lost: %s", self.config.port, exc)
        if self._lost is not None and not self._closing:
            self._lost(exc)


def _explain_open_error(port: str, exc: BaseException) -> str:
    text = str(exc)
    if isinstance(exc, TimeoutError):
        return f"serial port {port}: timed out opening it"
    if "Permission denied" in text or getattr(exc, "errno", None) == 13:
        return (
            f"serial port {port}: permission denied; add the user to the 'dialout' group "
            f"(sudo usermod -aG dialout $USER, then log in again)"
        )
    if "No such file" in text or "could not open port" in text:
        return f"serial port {port}: no such device; check the cable and transport.serial.port (or --port)"
    return f"serial port {port}: cannot open: {text}"
