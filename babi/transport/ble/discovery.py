"""Finding BLE devices: `babi scan`, and the fresh scan before every connect (bleak#676)."""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any

from bleak import BleakScanner
from bleak.backends.device import BLEDevice
from bleak.backends.scanner import AdvertisementData
from bleak.exc import BleakError
from bleak.uuids import normalize_uuid_str

from babi.config import BleConfig
from babi.errors import TransportError
from babi.transport.ble.config import CONFIG_SECTION, MODULES
from babi.transport.ble.errors import bluetooth_error

log = logging.getLogger(__name__)

STACK_TIMEOUT_S = 10.0
"""How long D-Bus and bluetoothd get to start or stop a scan before babi calls them hung."""

ScannerFactory = Callable[..., BleakScanner]
"""Builds a scanner; called with keyword arguments ``bluez={...}`` (and for `scan`,
``detection_callback``), the way `BleakScanner` itself is called."""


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
