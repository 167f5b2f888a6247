"""The ``[transport.ble]`` settings and the UART-bridge presets they name."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from bleak.uuids import normalize_uuid_str

from babi.errors import ConfigError

CONFIG_SECTION = "transport.ble"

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
