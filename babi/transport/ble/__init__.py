"""BLE transport: motor codes over a serial-over-BLE characteristic (bleak).

`config` holds the UART-bridge presets (the settings are `babi.config.BleConfig`),
`errors` turns the Bluetooth stack's failures into fixes, `discovery` finds devices, and
`transport` is the `Transport` itself. Names are imported lazily: reading a config that
mentions BLE must not import bleak.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "CONFIG_SECTION": "config",
    "HM10_CHARACTERISTIC_UUID": "config",
    "HM10_SERVICE_UUID": "config",
    "MODULES": "config",
    "NUS_RX_UUID": "config",
    "NUS_SERVICE_UUID": "config",
    "NUS_TX_UUID": "config",
    "BleModule": "config",
    "normalize_uuid": "config",
    "bluetooth_error": "errors",
    "ScannerFactory": "discovery",
    "ScanResult": "discovery",
    "find_device": "discovery",
    "scan": "discovery",
    "BleTransport": "transport",
    "ClientFactory": "transport",
    "NotificationCallback": "transport",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)
