"""BLE transport: motor codes over a serial-over-BLE characteristic (bleak).

`config` holds the settings and UART-bridge presets, `errors` turns the Bluetooth stack's
failures into fixes, `discovery` finds devices, and `transport` is the `Transport` itself.
"""

from babi.transport.ble.config import (
    CONFIG_SECTION,
    HM10_CHARACTERISTIC_UUID,
    HM10_SERVICE_UUID,
    MODULES,
    NUS_RX_UUID,
    NUS_SERVICE_UUID,
    NUS_TX_UUID,
    BleConfig,
    BleModule,
    ble_config,
)
from babi.transport.ble.errors import bluetooth_error
from babi.transport.ble.discovery import ScannerFactory, ScanResult, find_device, scan
from babi.transport.ble.transport import BleTransport, ClientFactory, NotificationCallback

__all__ = [
    "CONFIG_SECTION",
    "HM10_CHARACTERISTIC_UUID",
    "HM10_SERVICE_UUID",
    "MODULES",
    "NUS_RX_UUID",
    "NUS_SERVICE_UUID",
    "NUS_TX_UUID",
    "BleConfig",
    "BleModule",
    "BleTransport",
    "ClientFactory",
    "NotificationCallback",
    "ScanResult",
    "ScannerFactory",
    "ble_config",
    "bluetooth_error",
    "find_device",
    "scan",
]
