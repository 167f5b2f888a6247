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

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import re
from collections.abc import AsyncIterator, Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from bleak import BleakClient, BleakScanner
from bleak.backends.characteristic import BleakGATTCharacteristic
from bleak.backends.device import BLEDevice
from bleak.backends.scanner import AdvertisementData
from bleak.exc import (
    BleakBluetoothNotAvailableError,
    BleakBluetoothNotAvailableReason,
    BleakDBusError,
    BleakDeviceNotFoundError,
    BleakError,
)
from bleak.uuids import normalize_uuid_str

from babi.errors import ConfigError, LinkLostError, TransportError
from babi.protocol import MotorCode
from babi.transport import LostCallback, ensure_code

log = logging.getLogger(__name__)

CONFIG_SECTION = "transport.ble"
STACK_TIMEOUT_S = 10.0
"""How long D-Bus and bluetoothd get to start or stop a scan before babi calls them hung."""

HM10_SERVICE_UUID = normalize_uuid_str("ffe0")
HM10_CHARACTERISTIC_UUID = normalize_uuid_str("ffe1")
NUS_SERVICE_UUID = "6e400001-b5a3-f393-e0a9-e50e24dcca9e"
NUS_RX_UUID = "6e400002-b5a3-f393-e0a9-e50e24dcca9e"
"""Nordic UART RX: the host writes here (RX from the module's point of view)."""
NUS_TX_UUID = "6e400003-b5a3-f393-e0a9-e50e24dcca9e"
"""Nordic UART TX: the module notifies here."""


@dataclass(frozen=True, slots=True)
class BleModule:
    """A UART bridge preset: where codes are written and where the chip's replies arrive."""

    key: str
    service: str
    write_characteristic: str
    notify_characteristic: str
    description: str


MODULES: dict[str, BleModule] = {
    "hm10": BleModule(
        "hm10",
        HM10_SERVICE_UUID,
        HM10_CHARACTERISTIC_UUID,
        HM10_CHARACTERISTIC_UUID,
        "HM-10 / CC2541 / JDY-08 style, service FFE0, characteristic FFE1",
    ),
    "nus": BleModule(
        "nus",
        NUS_SERVICE_UUID,
        NUS_RX_UUID,
        NUS_TX_UUID,
        "Nordic UART Service (nRF51/52, ESP32 sketches), RX 6E400002, TX 6E400003",
    ),
}

_MAC = re.compile(r"^[0-9A-Fa-f]{2}(:[0-9A-Fa-f]{2}){5}$")
_APPLE_UUID = re.compile(r"^[0-9A-Fa-f]{8}-([0-9A-Fa-f]{4}-){3}[0-9A-Fa-f]{12}$")

ScannerFactory = Callable[..., BleakScanner]
"""Builds a scanner; called with keyword arguments ``bluez={...}`` (and for `scan`,
``detection_callback``), the way `BleakScanner` itself is called."""
ClientFactory = Callable[..., BleakClient]
"""Builds a client; called as ``factory(device, disconnected_callback=..., timeout=...,
bluez={...})``, the way `BleakClient` itself is called."""
NotificationCallback = Callable[[bytes], None]


def _uuid(value: str, key: str) -> str:
    try:
        return normalize_uuid_str(value.strip())
    except (ValueError, AttributeError):
        raise ConfigError(
            f"{CONFIG_SECTION}.{key} = {value!r} is not a Bluetooth UUID "
            f"(use a 16-bit one like 'ffe1' or a full one like '{NUS_RX_UUID}')"
        ) from None


@dataclass(frozen=True, slots=True)
class BleConfig:
    """The ``[transport.ble]`` config table; invalid values raise `ConfigError` naming the key."""

    address: str | None = None
    """Bluetooth address (``AA:BB:CC:DD:EE:FF``; a UUID on macOS). Wins over `name`."""
    name: str | None = None
    """Advertised local name to look for when no address is given (HM-10 default ``HMSoft``)."""
    module: str = "hm10"
    characteristic: str | None = None
    """Write characteristic; None takes the module preset's."""
    write_with_response: bool = False
    """HM-10 modules only offer write-without-response; with-response waits for an ack per code."""
    notify_characteristic: str | None = None
    """Where the chip's replies are notified (FFE1 on HM-10, 6E400003 on NUS); None: don't listen."""
    scan_timeout_s: float = 10.0
    connect_timeout_s: float = 20.0
    write_timeout_s: float = 2.0
    """A write that hangs this long counts as a lost link, so the scheduler is never stuck."""
    adapter: str | None = None
    """BlueZ adapter (``hci1``); None: the default one."""

    def __post_init__(self) -> None:
        address = self.address.strip() if isinstance(self.address, str) else self.address
        name = self.name.strip() if isinstance(self.name, str) else self.name
        if not address and not name:
            raise ConfigError(
                f"{CONFIG_SECTION}: set 'address' (find it with `babi scan`) or 'name' "
                f"(the advertised name, e.g. 'HMSoft')"
            )
        if address and not (_MAC.match(address) or _APPLE_UUID.match(address)):
            raise ConfigError(
                f"{CONFIG_SECTION}.address = {self.address!r} is not a Bluetooth address "
                f"(expected six hex pairs like 'AA:BB:CC:DD:EE:FF'; `babi scan` lists them)"
            )
        if self.module not in MODULES:
            raise ConfigError(
                f"{CONFIG_SECTION}.module = {self.module!r} is unknown (use one of: {', '.join(MODULES)})"
            )
        for key in ("scan_timeout_s", "connect_timeout_s", "write_timeout_s"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ConfigError(f"{CONFIG_SECTION}.{key} = {value!r} must be a positive number of seconds")
        if not isinstance(self.write_with_response, bool):
            raise ConfigError(
                f"{CONFIG_SECTION}.write_with_response = {self.write_with_response!r} must be true or false"
            )
        object.__setattr__(self, "address", address or None)
        object.__setattr__(self, "name", name or None)
        if self.characteristic is not None:
            object.__setattr__(self, "characteristic", _uuid(self.characteristic, "characteristic"))
        if self.notify_characteristic is not None:
            object.__setattr__(
                self, "notify_characteristic", _uuid(self.notify_characteristic, "notify_characteristic")
            )

    @property
    def preset(self) -> BleModule:
        return MODULES[self.module]

    @property
    def write_uuid(self) -> str:
        return self.characteristic or self.preset.write_characteristic

    @property
    def target(self) -> str:
        """How the wanted device is named in messages."""
        return self.address if self.address else f"named {self.name!r}"

    def bluez_args(self) -> dict[str, str]:
        return {"adapter": self.adapter} if self.adapter else {}


def ble_config(section: Any) -> BleConfig:
    """The `BleConfig` for the config loader's ``[transport.ble]`` section.

    Takes `babi.config.BleSection` (or any object or mapping with those names), where an
    empty string means "not set"; attributes it lacks keep `BleConfig`'s defaults.
    """
    values: dict[str, Any] = {}
    for f in fields(BleConfig):
        if isinstance(section, Mapping):
            if f.name not in section:
                continue
            value = section[f.name]
        elif hasattr(section, f.name):
            value = getattr(section, f.name)
        else:
            continue
        if value == "" and f.default is None:
            value = None
        values[f.name] = value
    return BleConfig(**values)


# --- turning the OS's failures into instructions ----------------------------------------

_GROUP_FIX = "add your user to the 'bluetooth' group (sudo usermod -aG bluetooth $USER), then log out and in again"
_POWER_FIX = "power the adapter on with `bluetoothctl power on` (if it stays off: `rfkill unblock bluetooth`)"
_BLUETOOTHD_FIX = "start it with `sudo systemctl start bluetooth` (on Debian/Raspberry Pi OS install it with `sudo apt install bluez`)"


def _system_bus_path() -> str:
    address = os.environ.get("DBUS_SYSTEM_BUS_ADDRESS", "unix:path=/run/dbus/system_bus_socket")
    return address.removeprefix("unix:path=").split(",")[0]


def bluetooth_error(exc: BaseException, *, doing: str) -> TransportError:
    """A `TransportError` that says what is wrong with the Bluetooth stack and what to do.

    bleak reports a missing D-Bus as a bare `FileNotFoundError`, a missing bluetoothd as a
    D-Bus error name, and an adapter that is off as a reason code; users need the fix.
    """
    what: str
    if isinstance(exc, BleakBluetoothNotAvailableError):
        reason = exc.reason
        if reason is BleakBluetoothNotAvailableReason.POWERED_OFF:
            what = f"the Bluetooth adapter is powered off; {_POWER_FIX}"
        elif reason is BleakBluetoothNotAvailableReason.NO_BLUETOOTH:
            what = (
                "this machine has no Bluetooth adapter; plug in a Bluetooth 4.0+ (BLE) adapter "
                "and check that `bluetoothctl list` shows it"
            )
        elif reason is BleakBluetoothNotAvailableReason.NO_BLE_CENTRAL_ROLE:
            what = "the Bluetooth adapter cannot scan or connect to BLE devices; use a Bluetooth 4.0+ (BLE) adapter"
        elif reason in (
            BleakBluetoothNotAvailableReason.DENIED_BY_SYSTEM,
            BleakBluetoothNotAvailableReason.DENIED_BY_USER,
            BleakBluetoothNotAvailableReason.DENIED_BY_UNKNOWN,
        ):
            what = f"not allowed to use Bluetooth ({exc.args[0]}); {_GROUP_FIX}"
        else:
            what = f"Bluetooth is not available ({exc.args[0]}); check `bluetoothctl show`"
    elif isinstance(exc, BleakDBusError):
        error = exc.dbus_error
        if error in ("org.freedesktop.DBus.Error.ServiceUnknown", "org.freedesktop.DBus.Error.NameHasNoOwner"):
            what = f"bluetoothd (BlueZ) is not running on the system D-Bus; {_BLUETOOTHD_FIX}"
        elif error in ("org.freedesktop.DBus.Error.AccessDenied", "org.bluez.Error.NotAuthorized"):
            what = f"the system D-Bus refused access to BlueZ ({exc}); {_GROUP_FIX}"
        elif error == "org.bluez.Error.NotReady":
            what = f"the Bluetooth adapter is not ready (powered off?); {_POWER_FIX}"
        else:
            what = f"BlueZ refused: {exc}"
    elif isinstance(exc, BleakDeviceNotFoundError):
        what = (
            f"BlueZ does not know device {exc.identifier}; make sure it is powered and in range "
            f"and check {CONFIG_SECTION}.address with `babi scan`"
        )
    elif isinstance(exc, PermissionError):
        what = f"permission denied ({exc}); {_GROUP_FIX}"
    elif isinstance(exc, (FileNotFoundError, ConnectionRefusedError)):
        what = (
            f"cannot reach the system D-Bus at {_system_bus_path()} ({exc.strerror or exc}); "
            f"BLE on Linux needs D-Bus and bluetoothd: start them with `sudo systemctl start dbus bluetooth` "
            f"(in a container, mount the host's /run/dbus)"
        )
    elif isinstance(exc, TimeoutError):
        what = "timed out"
    elif isinstance(exc, OSError):
        what = f"Bluetooth I/O error: {exc}"
    else:
        what = f"{type(exc).__name__}: {exc}"
    return TransportError(f"BLE: {doing}: {what}")


# --- finding devices -------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ScanResult:
    """One device heard while scanning."""

    address: str
    name: str | None
    rssi: int | None
    service_uuids: tuple[str, ...] = ()

    @property
    def module(self) -> str | None:
        """The preset this device advertises itself as, if it says (many HM-10s do not)."""
        for module in MODULES.values():
            if module.service in self.service_uuids:
                return module.key
        return None

    def as_dict(self) -> dict[str, Any]:
        return {
            "address": self.address,
            "name": self.name,
            "rssi": self.rssi,
            "service_uuids": list(self.service_uuids),
            "module": self.module,
        }

    @classmethod
    def from_advertisement(cls, device: BLEDevice, adv: AdvertisementData) -> ScanResult:
        return cls(
            address=device.address,
            name=adv.local_name or device.name,
            rssi=adv.rssi,
            service_uuids=tuple(normalize_uuid_str(u) for u in adv.service_uuids),
        )


@contextlib.asynccontextmanager
async def _scanning(
    scanner_factory: ScannerFactory, bluez: dict[str, str], *, doing: str
) -> AsyncIterator[BleakScanner]:
    """A started scanner; stack failures, including a stack that never answers, become `TransportError`."""
    try:
        scanner = scanner_factory(bluez=bluez)
        async with asyncio.timeout(STACK_TIMEOUT_S):
            await scanner.start()
    except TimeoutError as exc:
        raise TransportError(
            f"BLE: {doing}: the Bluetooth stack did not answer within {STACK_TIMEOUT_S:g} s; "
            f"check `systemctl status dbus bluetooth`"
        ) from exc
    except (BleakError, OSError) as exc:
        raise bluetooth_error(exc, doing=doing) from exc
    try:
        yield scanner
    finally:
        try:
            async with asyncio.timeout(STACK_TIMEOUT_S):
                await scanner.stop()
        except (BleakError, OSError) as exc:
            log.warning("BLE: stopping the scan failed: %s", exc)


def _by_signal(results: list[ScanResult]) -> list[ScanResult]:
    return sorted(results, key=lambda r: (r.rssi is None, -(r.rssi or 0), r.address))


async def scan(
    timeout_s: float,
    *,
    scanner_factory: ScannerFactory = BleakScanner,
    adapter: str | None = None,
    progress: Callable[[float, int], None] | None = None,
    tick_s: float = 0.1,
) -> list[ScanResult]:
    """Listen for `timeout_s` and return every device heard, strongest signal first.

    `progress(elapsed_s, devices_so_far)` is called every `tick_s` so a CLI can show life.
    """
    loop = asyncio.get_running_loop()
    async with _scanning(scanner_factory, {"adapter": adapter} if adapter else {}, doing="scanning") as scanner:
        start = loop.time()
        while (elapsed := loop.time() - start) < timeout_s:
            if progress is not None:
                progress(elapsed, len(scanner.discovered_devices_and_advertisement_data))
            await asyncio.sleep(min(tick_s, timeout_s - elapsed))
        found = scanner.discovered_devices_and_advertisement_data
    if progress is not None:
        progress(timeout_s, len(found))
    return _by_signal([ScanResult.from_advertisement(d, a) for d, a in found.values()])


async def find_device(config: BleConfig, scanner_factory: ScannerFactory = BleakScanner) -> BLEDevice:
    """Scan afresh until the configured device advertises; `TransportError` if it does not.

    This is the loop of `BleakScanner.find_device_by_address` / `find_device_by_filter`,
    run on an injected scanner so that it can also remember who else was heard: a user whose
    address is wrong sees the addresses that were there.
    """
    wanted_address = config.address.lower() if config.address else None

    def matches(device: BLEDevice, adv: AdvertisementData) -> bool:
        if wanted_address is not None:
            return device.address.lower() == wanted_address
        return config.name in (adv.local_name, device.name)

    heard: dict[str, ScanResult] = {}
    async with _scanning(scanner_factory, config.bluez_args(), doing=f"scanning for {config.target}") as scanner:
        try:
            async with asyncio.timeout(config.scan_timeout_s):
                async for device, adv in scanner.advertisement_data():
                    if matches(device, adv):
                        return device
                    heard[device.address] = ScanResult.from_advertisement(device, adv)
        except TimeoutError:
            pass
    key = "address" if config.address else "name"
    others = ", ".join(
        f"{r.address} {r.name or '(no name)'} {r.rssi} dBm" for r in _by_signal(list(heard.values()))[:8]
    )
    raise TransportError(
        f"BLE: no device {config.target} advertised within {config.scan_timeout_s:g} s. "
        f"Is the robot powered, in range and not connected to another host (a phone app)? "
        f"Check {CONFIG_SECTION}.{key} against `babi scan`. "
        + (f"Heard instead: {others}." if others else "No other BLE device was heard either.")
    )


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


# --- the transport ---------------------------------------------------------------------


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
        if config.notify_characteristic is not None:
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
