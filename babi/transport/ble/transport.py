"""The BLE link to the chip: motor codes written to a serial-over-BLE characteristic.

The thesis' chip takes its commands from the phone "via Bluetooth" (3.3, 3.4.4). Small
boards do that with a UART bridge module: HM-10 style (service FFE0, one characteristic
FFE1 for both directions) or the Nordic UART Service. The transport writes each six-byte
code to that characteristic and nothing else.

Reconnecting is not done here: bleak's maintainer leaves it to the application (bleak#82)
and babi's link supervisor owns the backoff. This transport reports a loss at once, once
per connection, and can be opened again; every `open` starts with a fresh scan because
BlueZ may drop a device from its cache and then refuse to connect by address (bleak#676).
"""

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from bleak import BleakClient, BleakScanner
from bleak.backends.characteristic import BleakGATTCharacteristic
from bleak.backends.device import BLEDevice
from bleak.exc import BleakError

from babi.config import BleConfig
from babi.errors import ConfigError, LinkLostError, TransportError
from babi.protocol import MotorCode
from babi.transport import LostCallback, ensure_code
from babi.transport.ble.config import CONFIG_SECTION, MODULES
from babi.transport.ble.discovery import ScannerFactory, find_device
from babi.transport.ble.errors import bluetooth_error

log = logging.getLogger(__name__)

ClientFactory = Callable[..., BleakClient]
"""Builds a client; called as ``factory(device, disconnected_callback=..., timeout=...,
bluez={...})``, the way `BleakClient` itself is called."""
NotificationCallback = Callable[[bytes], None]


def _describe_services(client: BleakClient) -> str:
    parts = []
    for service in client.services:
        chars = ", ".join(f"{c.uuid} [{', '.join(c.properties)}]" for c in service.characteristics)
        parts.append(f"service {service.uuid}: {chars or 'no characteristics'}")
    return "; ".join(parts) or "no services at all"


def _module_hint(client: BleakClient, config: BleConfig) -> str:
    for module in MODULES.values():
        if module.key != config.module and client.services.get_characteristic(module.write_characteristic):
            return f' This looks like a {module.description} module: set {CONFIG_SECTION}.module = "{module.key}".'
    return ""


@dataclass(eq=False)
class _Link:
    """One connection; loss is tracked per connection so it is reported exactly once."""

    device: BLEDevice
    client: BleakClient | None = None
    write_char: BleakGATTCharacteristic | None = None
    lost: bool = False
    reported: bool = False
    closing: bool = False
    label: str = ""


async def _quiet_disconnect(client: BleakClient) -> None:
    with contextlib.suppress(Exception):
        async with asyncio.timeout(10):
            await client.disconnect()


@dataclass(eq=False)
class BleTransport:
    """The `Transport` over BLE: one GATT write per motor code."""

    config: BleConfig
    scanner_factory: ScannerFactory = BleakScanner
    client_factory: ClientFactory = BleakClient
    notification_callback: NotificationCallback | None = None
    """Gets each notification's bytes; the daemon publishes them as `ChipNotification`."""
    _link: _Link | None = field(default=None, init=False, repr=False)
    _lost_callback: LostCallback | None = field(default=None, init=False, repr=False)
    _loop: asyncio.AbstractEventLoop | None = field(default=None, init=False, repr=False)
    _epoch: int = field(default=0, init=False, repr=False)
    """Bumped by `close`, so an `open` still connecting knows it was called off."""
    _open_lock: asyncio.Lock = field(default_factory=asyncio.Lock, init=False, repr=False)
    _write_lock: asyncio.Lock = field(default_factory=asyncio.Lock, init=False, repr=False)

    def __post_init__(self) -> None:
        if not (self.config.address or self.config.name):
            raise ConfigError(
                f"{CONFIG_SECTION}: set 'address' (find it with `babi scan`) or 'name' "
                f"(the advertised name, e.g. 'HMSoft')",
                key=f"{CONFIG_SECTION}.address",
            )

    @property
    def name(self) -> str:
        link = self._link
        return f"ble:{link.label}" if link is not None else f"ble:{self._wanted}"

    @property
    def _wanted(self) -> str:
        return self.config.address or repr(self.config.name)

    @property
    def is_connected(self) -> bool:
        link = self._link
        return link is not None and not link.lost and link.client is not None and link.client.is_connected

    def set_lost_callback(self, callback: LostCallback | None) -> None:
        self._lost_callback = callback

    def set_notification_callback(self, callback: NotificationCallback | None) -> None:
        self.notification_callback = callback

    async def open(self) -> None:
        async with self._open_lock:
            if self.is_connected:
                return
            await self.close()
            epoch = self._epoch
            self._loop = asyncio.get_running_loop()
            device = await find_device(self.config, self.scanner_factory)
            link = _Link(device=device, label=f"{device.name} ({device.address})" if device.name else device.address)
            try:
                client = self.client_factory(
                    device,
                    disconnected_callback=lambda _client: self._on_disconnected(link),
                    timeout=self.config.connect_timeout_s,
                    bluez=self.config.bluez_args(),
                )
            except (BleakError, OSError) as exc:
                raise bluetooth_error(exc, doing=f"connecting to {link.label}") from exc
            link.client = client
            try:
                await self._connect(link, client)
                if epoch != self._epoch:
                    raise TransportError(f"BLE: closed while connecting to {link.label}")
            except BaseException:
                link.closing = True
                await _quiet_disconnect(client)
                raise
            self._link = link
            log.info("BLE connected to %s, writing to %s", link.label, link.write_char)

    async def _connect(self, link: _Link, client: BleakClient) -> None:
        config = self.config
        try:
            async with asyncio.timeout(config.connect_timeout_s):
                await client.connect()
        except TimeoutError as exc:
            raise TransportError(
                f"BLE: connecting to {link.label} timed out after {config.connect_timeout_s:g} s; "
                f"is it in range and not connected to another host (a phone app)?"
            ) from exc
        except (BleakError, OSError) as exc:
            raise bluetooth_error(exc, doing=f"connecting to {link.label}") from exc
        link.write_char = self._resolve(
            client, link, config.write_uuid, "characteristic", ("write", "write-without-response")
        )
        if config.notify_characteristic:
            notify_char = self._resolve(
                client, link, config.notify_characteristic, "notify_characteristic", ("notify", "indicate")
            )
            try:
                await client.start_notify(notify_char, self._on_notification)
            except (BleakError, OSError) as exc:
                raise bluetooth_error(exc, doing=f"subscribing to {notify_char.uuid} on {link.label}") from exc
        if link.lost or not client.is_connected:
            raise TransportError(f"BLE: {link.label} disconnected while the link was being set up")

    def _resolve(
        self, client: BleakClient, link: _Link, uuid: str, key: str, wanted: tuple[str, ...]
    ) -> BleakGATTCharacteristic:
        try:
            char = client.services.get_characteristic(uuid)
        except BleakError as exc:
            raise TransportError(f"BLE: {link.label}: {exc} ({CONFIG_SECTION}.{key} = {uuid!r})") from exc
        if char is None:
            raise TransportError(
                f"BLE: {link.label} has no characteristic {uuid} ({CONFIG_SECTION}.{key}, "
                f"module {self.config.module!r}). It has: {_describe_services(client)}.{_module_hint(client, self.config)}"
            )
        if not any(p in char.properties for p in wanted):
            raise TransportError(
                f"BLE: characteristic {uuid} on {link.label} ({CONFIG_SECTION}.{key}) is "
                f"[{', '.join(char.properties)}], it needs one of: {', '.join(wanted)}"
            )
        if key == "characteristic":
            mode = "write" if self.config.write_with_response else "write-without-response"
            if mode not in char.properties:
                log.warning(
                    "%s: characteristic %s does not list %r (it lists %s); writing anyway",
                    link.label,
                    uuid,
                    mode,
                    char.properties,
                )
        return char

    async def send(self, code: MotorCode) -> None:
        data = ensure_code(code)
        link = self._link
        if link is None or not self.is_connected:
            raise LinkLostError(f"BLE: link to {link.label if link else self._wanted} is not connected")
        assert link.client is not None and link.write_char is not None
        async with self._write_lock:
            try:
                async with asyncio.timeout(self.config.write_timeout_s):
                    await link.client.write_gatt_char(link.write_char, data, response=self.config.write_with_response)
            except TimeoutError as exc:
                error = LinkLostError(
                    f"BLE: writing {code} to {link.label} timed out after {self.config.write_timeout_s:g} s"
                )
                self._mark_lost(link, error)
                raise error from exc
            except (BleakError, OSError) as exc:
                error = LinkLostError(f"BLE: writing {code} to {link.label} failed: {str(exc) or type(exc).__name__}")
                self._mark_lost(link, error)
                raise error from exc

    async def close(self) -> None:
        self._epoch += 1
        link, self._link = self._link, None
        if link is None:
            return
        link.closing = True
        if link.client is not None:
            await _quiet_disconnect(link.client)

    def _on_disconnected(self, link: _Link) -> None:
        # BlueZ calls this for our own disconnects too; those are not losses.
        self._mark_lost(link, LinkLostError(f"BLE: {link.label} disconnected"))

    def _mark_lost(self, link: _Link, error: LinkLostError) -> None:
        link.lost = True
        if link.closing or link.reported or link is not self._link:
            return
        link.reported = True
        log.warning("%s", error)
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        loop.call_soon_threadsafe(self._report_lost, link, error)

    def _report_lost(self, link: _Link, error: LinkLostError) -> None:
        if link.closing or link is not self._link:
            return  # closed (and maybe reopened) before the report ran: not news any more
        callback = self._lost_callback
        if callback is not None:
            callback(error)

    def _on_notification(self, _sender: BleakGATTCharacteristic, data: bytearray) -> None:
        callback = self.notification_callback
        if callback is None:
            return
        try:
            callback(bytes(data))
        except Exception:
            log.exception("notification callback failed on %r", bytes(data))
