"""The UART-bridge presets ``transport.ble.module`` names, and Bluetooth UUIDs in one form.

The settings themselves (`babi.config.BleConfig`, the ``[transport.ble]`` table) are
declared with the rest of the config; this module is what they check against. It imports
no bleak, so reading a config stays cheap.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

CONFIG_SECTION = "transport.ble"

_BASE_UUID = "-0000-1000-8000-00805f9b34fb"
_FULL_UUID = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$")
_SHORT_UUID = re.compile(r"^[0-9a-f]{4}([0-9a-f]{4})?$")


def normalize_uuid(value: str) -> str:
    """The 128-bit lowercase form of a 16-bit (``ffe1``), 32-bit or full UUID, as bleak's
    `normalize_uuid_str` gives it; ValueError for anything else."""
    text = value.strip().lower()
    if _SHORT_UUID.match(text):
        return text.rjust(8, "0") + _BASE_UUID
    if _FULL_UUID.match(text):
        return text
    raise ValueError(f"{value!r} is not a Bluetooth UUID")


HM10_SERVICE_UUID = normalize_uuid("ffe0")
HM10_CHARACTERISTIC_UUID = normalize_uuid("ffe1")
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

MAC_ADDRESS = re.compile(r"^[0-9A-Fa-f]{2}(:[0-9A-Fa-f]{2}){5}$")
APPLE_UUID = re.compile(r"^[0-9A-Fa-f]{8}-([0-9A-Fa-f]{4}-){3}[0-9A-Fa-f]{12}$")
"""macOS names peripherals by a UUID instead of an address."""
