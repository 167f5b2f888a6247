"""BleTransport and `babi scan` against a simulated radio behind bleak's backend seam.

There is no Bluetooth in this kernel, so the radio is `fake_bleak` (real `BleakScanner` /
`BleakClient`, fake backend). The "no D-Bus" and "no bluetoothd" cases run the real bleak
BlueZ backend against a missing socket and against a real, empty dbus-daemon.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import io
import json
import shutil
import subprocess
import threading
import time
from collections.abc import AsyncIterator, Callable, Iterator
from pathlib import Path

import pytest
from bleak.exc import BleakBluetoothNotAvailableError, BleakBluetoothNotAvailableReason, BleakDBusError

from babi.cli import main as cli_main
from babi.cli import scan as scan_cli
from babi.config import BleConfig, parse_config
from babi.errors import ConfigError, LinkLostError, TransportError
from babi.events import ChipNotification, EventBus
from babi.protocol import MotorCode
from babi.transport import Transport
from babi.transport.ble import (
    HM10_CHARACTERISTIC_UUID,
    HM10_SERVICE_UUID,
    NUS_RX_UUID,
    NUS_SERVICE_UUID,
    NUS_TX_UUID,
    BleTransport,
)
from babi.transport.ble import discovery as ble_scan

from .fake_bleak import FakePeripheral, FakeRadio, Write, nus_services

ROBOT = "C8:FD:19:4A:0B:01"
OTHER = "F0:0D:00:00:00:02"
UP = MotorCode.parse("00002+")
SPIN = MotorCode.parse("01200+")


class LostRecorder:
    def __init__(self) -> None:
        self.calls: list[BaseException | None] = []
        self.threads: list[int] = []
        self._event = asyncio.Event()

    def __call__(self, exc: BaseException | None) -> None:
        asyncio.get_running_loop()  # raises unless called on the loop
        self.calls.append(exc)
        self.threads.append(threading.get_ident())
        self._event.set()

    async def wait(self) -> None:
        await asyncio.wait_for(self._event.wait(), 1.0)
        self._event.clear()


@pytest.fixture
def radio() -> FakeRadio:
    return FakeRadio()


@pytest.fixture
async def make(radio: FakeRadio) -> AsyncIterator[Callable[..., BleTransport]]:
    made: list[BleTransport] = []

    def factory(**config: object) -> BleTransport:
        config.setdefault("scan_timeout_s", 0.5)
        transport = BleTransport(BleConfig(**config), scanner_factory=radio.scanner, client_factory=radio.client)  # type: ignore[arg-type]
        made.append(transport)
        return transport

    yield factory
    for transport in made:
        await transport.close()


# --- connecting and writing -------------------------------------------------------------


async def test_connects_by_address_and_writes_codes_without_response(radio, make):
    radio.add(FakePeripheral(OTHER, "Someone's watch", rssi=-40))
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT.lower())
    assert isinstance(transport, Transport)
    assert not transport.is_connected

    await transport.open()
    assert transport.is_connected
    assert transport.name == f"ble:HMSoft ({ROBOT})"
    await transport.send(UP)
    await transport.send(SPIN)

    assert robot.writes == [
        Write(HM10_CHARACTERISTIC_UUID, b"00002+", False),
        Write(HM10_CHARACTERISTIC_UUID, b"01200+", False),
    ]
    assert radio.peripherals[0].connect_attempts == 0


async def test_connects_by_advertised_name(radio, make):
    decoy = radio.add(FakePeripheral(OTHER, "HMSoft-kitchen", first_advert_after_s=0.001))
    robot = radio.add(FakePeripheral(ROBOT, "BaBi", first_advert_after_s=0.02))
    transport = make(name="BaBi")
    await transport.open()
    await transport.send(UP)
    assert robot.writes == [Write(HM10_CHARACTERISTIC_UUID, b"00002+", False)]
    assert decoy.connect_attempts == 0


async def test_nus_module_writes_rx_with_response(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "babi-nrf", services=nus_services()))
    transport = make(address=ROBOT, module="nus", write_with_response=True)
    await transport.open()
    await transport.send(SPIN)
    assert robot.writes == [Write(NUS_RX_UUID, b"01200+", True)]


async def test_explicit_characteristic_overrides_the_preset(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "babi-nrf", services=nus_services()))
    transport = make(address=ROBOT, characteristic=NUS_RX_UUID.upper())
    await transport.open()
    await transport.send(UP)
    assert robot.writes == [Write(NUS_RX_UUID, b"00002+", False)]


async def test_only_motor_codes_reach_the_wire(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT)
    await transport.open()
    with pytest.raises(TypeError, match="MotorCode"):
        await transport.send("00002+")  # type: ignore[arg-type]
    assert robot.writes == []


async def test_adapter_is_passed_to_bluez(radio, make):
    radio.add(FakePeripheral(ROBOT, "HMSoft"))
    await make(address=ROBOT, adapter="hci1").open()
    assert radio.adapters_used == ["hci1"]


# --- notifications ----------------------------------------------------------------------


async def test_notifications_reach_the_bus_as_chip_notifications(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT, notify_characteristic="FFE1")
    bus = EventBus()
    got: list[ChipNotification] = []
    arrived = asyncio.Event()

    def on_event(event: ChipNotification) -> None:
        got.append(event)
        arrived.set()

    bus.add_listener(on_event, ChipNotification)
    loop = asyncio.get_running_loop()
    transport.set_notification_callback(
        lambda data: bus.publish(ChipNotification(t=loop.time(), transport=transport.name, data=data))
    )
    await transport.open()
    assert robot.notify(HM10_CHARACTERISTIC_UUID, b"OK+\r\n")
    await asyncio.wait_for(arrived.wait(), 1.0)
    assert [(e.transport, e.data) for e in got] == [(f"ble:HMSoft ({ROBOT})", b"OK+\r\n")]
    assert isinstance(got[0].data, bytes)


async def test_nus_notifications_come_from_tx(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "babi-nrf", services=nus_services()))
    transport = make(address=ROBOT, module="nus", notify_characteristic=NUS_TX_UUID)
    received: list[bytes] = []
    transport.set_notification_callback(received.append)
    await transport.open()
    assert not robot.notify(NUS_RX_UUID, b"x")  # not subscribed there
    assert robot.notify(NUS_TX_UUID, b"\x01\x02")
    await asyncio.sleep(0.01)
    assert received == [b"\x01\x02"]


async def test_a_raising_notification_callback_keeps_the_link(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT, notify_characteristic="ffe1")

    def broken(data: bytes) -> None:
        raise RuntimeError("observer bug")

    transport.set_notification_callback(broken)
    await transport.open()
    robot.notify("ffe1", b"hi")
    await asyncio.sleep(0.01)
    assert transport.is_connected
    await transport.send(UP)
    assert robot.writes[-1].data == b"00002+"


async def test_notify_characteristic_that_cannot_notify_is_refused(radio, make):
    radio.add(FakePeripheral(ROBOT, "babi-nrf", services=nus_services()))
    transport = make(address=ROBOT, module="nus", notify_characteristic=NUS_RX_UUID)
    with pytest.raises(TransportError, match=r"notify_characteristic\).*needs one of: notify, indicate"):
        await transport.open()
    assert not radio.peripherals[0].connected


# --- finding and resolving fail clearly ---------------------------------------------------


async def test_device_not_found_names_the_address_and_who_was_heard(radio, make):
    radio.add(FakePeripheral(OTHER, "Someone's watch", rssi=-71))
    transport = make(address=ROBOT, scan_timeout_s=0.1)
    with pytest.raises(TransportError) as info:
        await transport.open()
    message = str(info.value)
    assert not isinstance(info.value, LinkLostError)
    assert f"no device {ROBOT} advertised within 0.1 s" in message
    assert "transport.ble.address" in message and "babi scan" in message
    assert f"Heard instead: {OTHER} Someone's watch -71 dBm" in message
    assert not transport.is_connected


async def test_device_not_found_by_name_with_silent_air(radio, make):
    transport = make(name="BaBi", scan_timeout_s=0.05)
    with pytest.raises(TransportError, match=r"named 'BaBi'.*transport\.ble\.name.*No other BLE device was heard"):
        await transport.open()


async def test_missing_characteristic_lists_what_exists_and_disconnects(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "babi-nrf", services=nus_services()))
    transport = make(address=ROBOT)  # hm10 preset, but the chip speaks NUS
    with pytest.raises(TransportError) as info:
        await transport.open()
    message = str(info.value)
    assert f"has no characteristic {HM10_CHARACTERISTIC_UUID}" in message
    assert "transport.ble.characteristic" in message
    assert (
        f"service {NUS_SERVICE_UUID}: {NUS_RX_UUID} [write, write-without-response], {NUS_TX_UUID} [notify]" in message
    )
    assert "00002a29-0000-1000-8000-00805f9b34fb [read]" in message
    assert 'transport.ble.module = "nus"' in message
    assert not robot.connected
    assert not transport.is_connected
    with pytest.raises(LinkLostError):
        await transport.send(UP)


async def test_connect_timeout_is_a_clear_error(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft", connect_delay_s=5.0))
    transport = make(address=ROBOT, connect_timeout_s=0.05)
    started = time.monotonic()
    with pytest.raises(TransportError, match=r"connecting to HMSoft .* timed out after 0\.05 s"):
        await transport.open()
    assert time.monotonic() - started < 1.0
    assert not robot.connected


# --- losing the link ----------------------------------------------------------------------


async def test_drop_mid_stream_reports_once_then_sends_fail(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT)
    lost = LostRecorder()
    transport.set_lost_callback(lost)
    await transport.open()
    await transport.send(UP)

    robot.drop_link()
    await lost.wait()
    assert not transport.is_connected
    with pytest.raises(LinkLostError, match=rf"HMSoft \({ROBOT}\)"):
        await transport.send(SPIN)
    await transport.close()
    await asyncio.sleep(0.02)

    assert len(lost.calls) == 1
    assert isinstance(lost.calls[0], LinkLostError) and ROBOT in str(lost.calls[0])
    assert lost.threads == [threading.get_ident()]
    assert robot.writes == [Write(HM10_CHARACTERISTIC_UUID, b"00002+", False)]


async def test_failed_write_is_a_lost_link_reported_once(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT)
    lost = LostRecorder()
    transport.set_lost_callback(lost)
    await transport.open()
    robot.fail_writes = BleakDBusError("org.bluez.Error.Failed", ["Not connected"])

    with pytest.raises(LinkLostError, match=rf"writing 00002\+ to HMSoft \({ROBOT}\) failed: .*Not connected"):
        await transport.send(UP)
    await lost.wait()
    with pytest.raises(LinkLostError, match="not connected"):
        await transport.send(UP)
    robot.drop_link()
    await asyncio.sleep(0.02)
    assert len(lost.calls) == 1


async def test_hung_write_times_out_as_lost_link(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft", write_delay_s=5.0))
    transport = make(address=ROBOT, write_timeout_s=0.05)
    lost = LostRecorder()
    transport.set_lost_callback(lost)
    await transport.open()
    with pytest.raises(LinkLostError, match=r"timed out after 0\.05 s"):
        await transport.send(UP)
    await lost.wait()
    assert robot.writes == []


async def test_write_with_response_on_an_hm10_fails_with_the_gatt_reason(radio, make, caplog):
    radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT, write_with_response=True)
    await transport.open()
    assert "does not list 'write'" in caplog.text
    with pytest.raises(LinkLostError, match="Write Not Permitted"):
        await transport.send(UP)


async def test_close_is_not_a_loss_and_is_idempotent(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT)
    lost = LostRecorder()
    transport.set_lost_callback(lost)
    await transport.close()  # never opened
    await transport.open()
    await transport.close()
    await transport.close()
    await asyncio.sleep(0.02)
    assert lost.calls == []
    assert not robot.connected
    assert not transport.is_connected
    with pytest.raises(LinkLostError):
        await transport.send(UP)


async def test_reopens_after_refusals_with_a_fresh_scan_each_time(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft", refuse_connections=2))
    transport = make(address=ROBOT)
    lost = LostRecorder()
    transport.set_lost_callback(lost)

    for attempt in (1, 2):
        with pytest.raises(
            TransportError, match=r"BlueZ refused: \[org\.bluez\.Error\.Failed\] le-connection-abort-by-local"
        ):
            await transport.open()
        assert robot.connect_attempts == attempt
        assert not transport.is_connected
    await transport.open()
    await transport.send(UP)
    assert radio.scans_started == 3
    assert robot.connections == 1

    robot.drop_link()
    await lost.wait()
    await transport.open()  # what the supervisor does after the loss
    await transport.send(SPIN)
    robot.drop_link()
    await lost.wait()

    assert radio.scans_started == 4
    assert robot.connections == 2
    assert len(lost.calls) == 2  # once per connection
    assert [w.data for w in robot.writes] == [b"00002+", b"01200+"]


async def test_drop_while_setting_up_fails_the_open_not_the_link(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft", drop_after_connect=True))
    transport = make(address=ROBOT, notify_characteristic="ffe1")
    lost = LostRecorder()
    transport.set_lost_callback(lost)
    with pytest.raises(TransportError, match="disconnected while the link was being set up"):
        await transport.open()
    assert not transport.is_connected
    await transport.open()
    await transport.send(UP)
    await asyncio.sleep(0.02)
    assert lost.calls == []
    assert robot.connections == 2 and len(robot.writes) == 1


async def test_close_during_open_calls_the_connection_off(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft", connect_delay_s=0.05))
    transport = make(address=ROBOT)
    opening = asyncio.create_task(transport.open())
    while robot.connect_attempts == 0:
        await asyncio.sleep(0.005)
    await transport.close()
    with pytest.raises(TransportError, match="closed while connecting"):
        await opening
    assert not transport.is_connected and not robot.connected


async def test_cancelled_open_leaves_nothing_connected(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft", drop_after_connect=False))
    transport = make(address=ROBOT, notify_characteristic="ffe1")
    opening = asyncio.create_task(transport.open())
    while not robot.connected:
        await asyncio.sleep(0)
    opening.cancel()  # lands in start_notify, after the link is up
    with pytest.raises(asyncio.CancelledError):
        await opening
    assert not robot.connected and not transport.is_connected


async def test_a_loss_closed_before_it_is_reported_stays_quiet(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT)
    lost = LostRecorder()
    transport.set_lost_callback(lost)
    await transport.open()
    robot.fail_writes = OSError(5, "Input/output error")
    with pytest.raises(LinkLostError, match="Input/output error"):
        await transport.send(UP)
    await transport.close()  # before the loop ran the scheduled report
    robot.fail_writes = None
    await transport.open()
    await asyncio.sleep(0.02)
    assert lost.calls == []
    assert transport.is_connected


async def test_open_on_an_open_link_keeps_it(radio, make):
    robot = radio.add(FakePeripheral(ROBOT, "HMSoft"))
    transport = make(address=ROBOT)
    await transport.open()
    await transport.open()
    assert robot.connections == 1 and radio.scans_started == 1


# --- the Bluetooth stack is missing or off --------------------------------------------------

STACK_FAILURES = [
    pytest.param(
        lambda: FileNotFoundError(2, "No such file or directory"),
        ["cannot reach the system D-Bus", "sudo systemctl start dbus bluetooth"],
        id="no-dbus",
    ),
    pytest.param(
        lambda: BleakDBusError(
            "org.freedesktop.DBus.Error.ServiceUnknown", ["The name org.bluez was not provided by any .service files"]
        ),
        ["bluetoothd (BlueZ) is not running", "sudo systemctl start bluetooth"],
        id="no-bluetoothd",
    ),
    pytest.param(
        lambda: BleakDBusError("org.freedesktop.DBus.Error.AccessDenied", ["Rejected send message"]),
        ["refused access to BlueZ", "'bluetooth' group", "usermod -aG bluetooth"],
        id="not-in-group",
    ),
    pytest.param(
        lambda: PermissionError(13, "Permission denied"), ["permission denied", "'bluetooth' group"], id="permission"
    ),
    pytest.param(
        lambda: BleakBluetoothNotAvailableError(
            "No powered Bluetooth adapters found. Turn on Bluetooth and try again.",
            BleakBluetoothNotAvailableReason.POWERED_OFF,
        ),
        ["adapter is powered off", "bluetoothctl power on", "rfkill unblock bluetooth"],
        id="adapter-off",
    ),
    pytest.param(
        lambda: BleakBluetoothNotAvailableError(
            "No Bluetooth adapters found.", BleakBluetoothNotAvailableReason.NO_BLUETOOTH
        ),
        ["no Bluetooth adapter", "bluetoothctl list"],
        id="no-adapter",
    ),
]


@pytest.mark.parametrize(("failure", "phrases"), STACK_FAILURES)
async def test_stack_failures_say_what_to_do(radio, make, failure, phrases):
    radio.add(FakePeripheral(ROBOT, "HMSoft"))
    radio.failure = failure
    transport = make(address=ROBOT)
    with pytest.raises(TransportError) as info:
        await transport.open()
    message = str(info.value)
    assert message.startswith(f"BLE: scanning for {ROBOT}: ")
    for phrase in phrases:
        assert phrase in message
    assert type(info.value.__cause__) is type(failure())


def test_real_bleak_without_dbus(monkeypatch, tmp_path):
    monkeypatch.setenv("DBUS_SYSTEM_BUS_ADDRESS", f"unix:path={tmp_path}/no-such-socket")
    transport = BleTransport(BleConfig(address=ROBOT, scan_timeout_s=0.5))
    with pytest.raises(TransportError, match=rf"cannot reach the system D-Bus at {tmp_path}/no-such-socket"):
        asyncio.run(transport.open())


OPEN_POLICY = '<allow send_destination="*" eavesdrop="true"/><allow eavesdrop="true"/><allow own="*"/>'
DEAF_POLICY = '<allow send_destination="*"/><allow own="*"/>'
"""Lets the client send but never receive: a bus that does not answer."""

BUS_CONFIG = """<!DOCTYPE busconfig PUBLIC "-//freedesktop//DTD D-Bus Bus Configuration 1.0//EN"
 "http://www.freedesktop.org/standards/dbus/1.0/busconfig.dtd">
<busconfig>
  <type>custom</type>
  <listen>unix:path={socket}</listen>
  <auth>EXTERNAL</auth>
  <policy context="default">{policy}</policy>
</busconfig>
"""


@contextlib.contextmanager
def system_bus(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, policy: str) -> Iterator[Path]:
    """A real dbus-daemon standing in for the system bus; nobody on it owns org.bluez."""
    exe = shutil.which("dbus-daemon")
    if exe is None:
        pytest.skip("dbus-daemon is not installed")
    socket = tmp_path / "system_bus_socket"
    config = tmp_path / "bus.conf"
    config.write_text(BUS_CONFIG.format(socket=socket, policy=policy))
    proc = subprocess.Popen(
        [exe, f"--config-file={config}", "--nofork"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 5
        while not socket.exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail("dbus-daemon did not start")
            time.sleep(0.01)
        monkeypatch.setenv("DBUS_SYSTEM_BUS_ADDRESS", f"unix:path={socket}")
        yield socket
    finally:
        proc.terminate()
        proc.wait(5)


@pytest.fixture
def bus_without_bluez(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A host with D-Bus but no bluetoothd."""
    with system_bus(tmp_path, monkeypatch, OPEN_POLICY) as socket:
        yield socket


def test_real_bleak_with_a_bus_that_never_answers(tmp_path, monkeypatch):
    monkeypatch.setattr(ble_scan, "STACK_TIMEOUT_S", 0.3)
    transport = BleTransport(BleConfig(address=ROBOT, scan_timeout_s=0.5))
    with system_bus(tmp_path, monkeypatch, DEAF_POLICY):
        started = time.monotonic()
        with pytest.raises(TransportError, match=r"the Bluetooth stack did not answer within 0\.3 s"):
            asyncio.run(transport.open())
        assert time.monotonic() - started < 3


def test_real_bleak_with_dbus_but_no_bluetoothd(bus_without_bluez):
    transport = BleTransport(BleConfig(name="BaBi", scan_timeout_s=0.5))
    with pytest.raises(TransportError, match=r"bluetoothd \(BlueZ\) is not running.*systemctl start bluetooth"):
        asyncio.run(transport.open())


# --- config -----------------------------------------------------------------------------


def test_config_normalizes_and_defaults():
    config = BleConfig(address=f" {ROBOT} ", characteristic="FFE1", notify_characteristic="ffe1")
    assert config.address == ROBOT
    assert config.characteristic == HM10_CHARACTERISTIC_UUID
    assert BleConfig(name="BaBi").write_uuid == HM10_CHARACTERISTIC_UUID
    assert BleConfig(name="BaBi", module="nus").write_uuid == NUS_RX_UUID
    assert BleConfig(name="BaBi").preset.service == HM10_SERVICE_UUID
    assert BleConfig(address=ROBOT, module="nus", write_with_response=True).write_uuid == NUS_RX_UUID


@pytest.mark.parametrize(
    ("values", "pattern"),
    [
        ({"address": "C8:FD:19:4A:0B"}, r"transport\.ble\.address: 'C8:FD:19:4A:0B' is not a Bluetooth address"),
        ({"name": "BaBi", "module": "hc05"}, r"transport\.ble\.module: 'hc05' is unknown \(use one of: hm10, nus\)"),
        (
            {"name": "BaBi", "characteristic": "ffz1"},
            r"transport\.ble\.characteristic: 'ffz1' is not a Bluetooth UUID",
        ),
        ({"name": "BaBi", "notify_characteristic": " "}, r"transport\.ble\.notify_characteristic: ' ' is not"),
        ({"name": "BaBi", "scan_timeout_s": 0}, r"transport\.ble\.scan_timeout_s: must be > 0"),
        ({"name": "BaBi", "connect_timeout_s": "20"}, r"transport\.ble\.connect_timeout_s: must be a number"),
        ({"name": "BaBi", "write_with_response": "yes"}, r"write_with_response: must be true or false"),
    ],
)
def test_bad_config_names_the_key(values, pattern):
    with pytest.raises(ConfigError, match=pattern):
        BleConfig(**values)


def test_ble_needs_an_address_or_a_name():
    # kind = "ble" with neither address nor name says what to set, at load and in the transport.
    with pytest.raises(
        ConfigError,
        match=r"x.toml:1: transport\.ble\.address: set transport\.ble\.address .*babi scan.* or transport\.ble\.name",
    ):
        parse_config('[transport]\nkind = "ble"\n', source="x.toml")
    with pytest.raises(ConfigError, match=r"transport\.ble: set 'address' .*babi scan.* or 'name'"):
        BleTransport(BleConfig())


def test_ble_config_from_the_loaders_section():
    config = parse_config('[transport]\nkind = "ble"\n[transport.ble]\nname = "BaBi"\n').transport.ble
    assert (config.address, config.name, config.characteristic, config.notify_characteristic) == ("", "BaBi", "", "")
    assert config.write_uuid == HM10_CHARACTERISTIC_UUID
    config = parse_config(
        f'[transport.ble]\naddress = "{ROBOT}"\nmodule = "nus"\n'
        'notify_characteristic = "6E400003-B5A3-F393-E0A9-E50E24DCCA9E"\nconnect_timeout_s = 3.0\n'
    ).transport.ble
    assert (config.address, config.write_uuid, config.notify_characteristic, config.connect_timeout_s) == (
        ROBOT,
        NUS_RX_UUID,
        NUS_TX_UUID,
        3.0,
    )
    assert BleConfig(address=ROBOT, adapter="", write_timeout_s=0.5) == BleConfig(address=ROBOT, write_timeout_s=0.5)
    with pytest.raises(ConfigError, match=r"x.toml:2: transport\.ble\.address: 'nope'"):
        parse_config('[transport.ble]\naddress = "nope"\n', source="x.toml")


def test_unknown_config_key_is_refused():
    with pytest.raises(ConfigError, match=r"transport.ble.adress: unknown key \(known keys here: adapter, address"):
        parse_config(f'[transport.ble]\nadress = "{ROBOT}"\n')


# --- babi scan --------------------------------------------------------------------------


def scan_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="babi")
    scan_cli.register(parser.add_subparsers())
    return parser.parse_args(["scan", *argv])


class TtyBuffer(io.StringIO):
    def isatty(self) -> bool:
        return True


def crowded_radio() -> FakeRadio:
    radio = FakeRadio()
    radio.add(FakePeripheral("11:11:11:11:11:11", "far away", rssi=-88))
    radio.add(FakePeripheral(ROBOT, "HMSoft", rssi=-41, advertised_uuids=(HM10_SERVICE_UUID,)))
    radio.add(
        FakePeripheral(
            "22:22:22:22:22:22", None, rssi=-63, services=nus_services(), advertised_uuids=(NUS_SERVICE_UUID,)
        )
    )
    return radio


def test_scan_lists_devices_strongest_first_with_progress():
    out, err = io.StringIO(), io.StringIO()
    code = scan_cli.handle_scan(
        scan_args("--timeout", "0.2"), scanner_factory=crowded_radio().scanner, stdout=out, stderr=err
    )
    assert code == 0
    lines = out.getvalue().splitlines()
    assert lines[0].split() == ["RSSI", "ADDRESS", "NAME", "MODULE"]
    assert [line.split()[2] for line in lines[1:]] == [ROBOT, "22:22:22:22:22:22", "11:11:11:11:11:11"]
    assert lines[1].split() == ["-41", "dBm", ROBOT, "HMSoft", "hm10"]
    assert lines[2].split() == ["-63", "dBm", "22:22:22:22:22:22", "(no", "name)", "nus"]
    assert err.getvalue() == "scanning for BLE devices for 0.2 s...\nscan done: 3 device(s) heard\n"


def test_scan_json():
    out, err = io.StringIO(), io.StringIO()
    scan_cli.handle_scan(
        scan_args("--timeout", "0.1", "--json"), scanner_factory=crowded_radio().scanner, stdout=out, stderr=err
    )
    devices = json.loads(out.getvalue())
    assert [(d["address"], d["name"], d["rssi"], d["module"]) for d in devices] == [
        (ROBOT, "HMSoft", -41, "hm10"),
        ("22:22:22:22:22:22", None, -63, "nus"),
        ("11:11:11:11:11:11", "far away", -88, None),
    ]
    assert devices[0]["service_uuids"] == [HM10_SERVICE_UUID]


def test_scan_spinner_on_a_terminal():
    err = TtyBuffer()
    scan_cli.handle_scan(
        scan_args("--timeout", "0.35"), scanner_factory=crowded_radio().scanner, stdout=io.StringIO(), stderr=err
    )
    frames = [f for f in err.getvalue().split("\r") if "scanning" in f]
    assert len(frames) >= 3
    assert frames[0].endswith("0 device(s) heard")
    assert frames[-1].endswith("3 device(s) heard")
    assert err.getvalue().endswith("\r\033[Kscan done: 3 device(s) heard\n")


def test_scan_with_nobody_around_says_so():
    out, err = io.StringIO(), io.StringIO()
    assert (
        scan_cli.handle_scan(
            scan_args("--timeout", "0.05"), scanner_factory=FakeRadio().scanner, stdout=out, stderr=err
        )
        == 0
    )
    assert out.getvalue() == ""
    assert "no BLE device heard in 0.05 s" in err.getvalue()
    assert "HC-05" in err.getvalue()


def test_scan_uses_the_adapter_given():
    radio = crowded_radio()
    scan_cli.handle_scan(
        scan_args("--timeout", "0.05", "--adapter", "hci2"),
        scanner_factory=radio.scanner,
        stdout=io.StringIO(),
        stderr=io.StringIO(),
    )
    assert radio.adapters_used == ["hci2"]


def test_scan_stack_failure_is_a_transport_error():
    radio = crowded_radio()
    radio.failure = lambda: BleakBluetoothNotAvailableError(
        "No powered Bluetooth adapters found.", BleakBluetoothNotAvailableReason.POWERED_OFF
    )
    err = io.StringIO()
    with pytest.raises(
        TransportError, match=r"^BLE: scanning: the Bluetooth adapter is powered off; .*bluetoothctl power on"
    ):
        scan_cli.handle_scan(
            scan_args("--timeout", "0.1"), scanner_factory=radio.scanner, stdout=io.StringIO(), stderr=err
        )
    assert "scan done" not in err.getvalue()


def test_scan_rejects_a_bad_timeout(capsys):
    with pytest.raises(SystemExit) as info:
        scan_args("--timeout", "0")
    assert info.value.code == 2
    assert "the scan timeout must be positive" in capsys.readouterr().err


def test_babi_scan_without_dbus_exits_1_with_the_fix(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("DBUS_SYSTEM_BUS_ADDRESS", f"unix:path={tmp_path}/no-such-socket")
    assert cli_main(["scan", "--timeout", "0.2"]) == 1
    err = capsys.readouterr().err
    assert "babi: BLE: scanning: cannot reach the system D-Bus" in err
    assert "sudo systemctl start dbus bluetooth" in err


def test_babi_scan_without_bluetoothd_exits_1_with_the_fix(bus_without_bluez, capsys):
    assert cli_main(["scan", "--timeout", "0.2"]) == 1
    assert "babi: BLE: scanning: bluetoothd (BlueZ) is not running" in capsys.readouterr().err
