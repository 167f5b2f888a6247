"""Turning the Bluetooth stack's failures into instructions.

bleak reports a missing D-Bus as a bare `FileNotFoundError`, a missing bluetoothd as a D-Bus
error name and an adapter that is off as a reason code; a user needs the fix, so every one
of them becomes a `TransportError` that says what to do.
"""

from __future__ import annotations

import os

from bleak.exc import (
    BleakBluetoothNotAvailableError,
    BleakBluetoothNotAvailableReason,
    BleakDBusError,
    BleakDeviceNotFoundError,
)

from babi.errors import TransportError
from babi.transport.ble.config import CONFIG_SECTION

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
