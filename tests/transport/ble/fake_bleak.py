"""A simulated Bluetooth radio behind bleak's public backend seam.

bleak lets the caller pick the backend class (``BleakScanner(backend=...)``,
``BleakClient(device, backend=...)``) and passes extra keyword arguments through to it, so
these backends receive the `FakeRadio` they simulate as ``radio=``. Everything above the
backend is bleak's own code: the scanner's advertisement queue, characteristic lookup,
callback wrapping, the ``disconnected_callback(client)`` partial.

The simulation follows BlueZ where it matters for a transport: advertisements arrive on
the loop some time after ``start()``; a connected peripheral stops advertising; the
disconnected callback also fires for a disconnect the host asked for; after a disconnect
``services`` is gone; a refused connection is ``org.bluez.Error.Failed``.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from bleak import BleakClient, BleakScanner
from bleak.backends.characteristic import BleakGATTCharacteristic
from bleak.backends.client import BaseBleakClient, NotifyCallback
from bleak.backends.descriptor import BleakGATTDescriptor
from bleak.backends.device import BLEDevice
from bleak.backends.scanner import AdvertisementData, AdvertisementDataCallback, BaseBleakScanner
from bleak.backends.service import BleakGATTService, BleakGATTServiceCollection
from bleak.exc import BleakDBusError, BleakDeviceNotFoundError, BleakError, BleakGATTProtocolError
from bleak.uuids import normalize_uuid_str

from babi.transport.ble import HM10_CHARACTERISTIC_UUID, HM10_SERVICE_UUID, NUS_RX_UUID, NUS_SERVICE_UUID, NUS_TX_UUID


@dataclass(frozen=True)
class FakeCharacteristic:
    uuid: str
    properties: tuple[str, ...]


@dataclass(frozen=True)
class FakeService:
    uuid: str
    characteristics: tuple[FakeCharacteristic, ...]


DEVICE_INFORMATION = FakeService(
    normalize_uuid_str("180a"), (FakeCharacteristic(normalize_uuid_str("2a29"), ("read",)),)
)


def hm10_services() -> tuple[FakeService, ...]:
    """An HM-10: one characteristic FFE1 for both directions, no write-with-response."""
    return (
        DEVICE_INFORMATION,
        FakeService(
            HM10_SERVICE_UUID,
            (FakeCharacteristic(HM10_CHARACTERISTIC_UUID, ("read", "write-without-response", "notify")),),
        ),
    )


def nus_services() -> tuple[FakeService, ...]:
    return (
        DEVICE_INFORMATION,
        FakeService(
            NUS_SERVICE_UUID,
            (
                FakeCharacteristic(NUS_RX_UUID, ("write", "write-without-response")),
                FakeCharacteristic(NUS_TX_UUID, ("notify",)),
            ),
        ),
    )


@dataclass(frozen=True)
class Write:
    """What reached the peripheral: characteristic UUID, bytes, and the write type used."""

    characteristic: str
    data: bytes
    response: bool


@dataclass(eq=False)
class FakePeripheral:
    address: str
    name: str | None
    services: tuple[FakeService, ...] = field(default_factory=hm10_services)
    rssi: int = -60
    advertised_uuids: tuple[str, ...] = ()
    first_advert_after_s: float = 0.005
    advertise_every_s: float = 0.02
    in_range: bool = True
    refuse_connections: int = 0
    """This many connection attempts fail (``le-connection-abort-by-local``) before one works."""
    connect_delay_s: float = 0.0
    write_delay_s: float = 0.0
    drop_after_connect: bool = False
    """Go away right after accepting a connection, while the host is still setting it up."""
    fail_writes: BaseException | None = None
    """Raised by every write while set, with the link staying up (as a GATT error would)."""
    writes: list[Write] = field(default_factory=list)
    connect_attempts: int = 0
    connections: int = 0
    client: FakeClientBackend | None = None

    @property
    def connected(self) -> bool:
        return self.client is not None

    def drop_link(self) -> None:
        """The peripheral goes away (power, range): BlueZ reports it on the loop, soon."""
        client = self.client
        if client is not None:
            asyncio.get_running_loop().call_soon(client.on_link_down)

    def notify(self, uuid: str, data: bytes) -> bool:
        """Send a notification; False if the host has not subscribed to `uuid`."""
        client = self.client
        if client is None:
            return False
        callback = client.notify_callback_for(normalize_uuid_str(uuid))
        if callback is None:
            return False
        asyncio.get_running_loop().call_soon(callback, bytearray(data))
        return True


@dataclass(eq=False)
class FakeRadio:
    """The air around the host: which peripherals exist and whether the stack works at all."""

    peripherals: list[FakePeripheral] = field(default_factory=list)
    failure: Callable[[], BaseException] | None = None
    """Builds the error every scan start and connect raises (no D-Bus, no bluetoothd, adapter off)."""
    scans_started: int = 0
    adapters_used: list[str | None] = field(default_factory=list)

    def add(self, peripheral: FakePeripheral) -> FakePeripheral:
        self.peripherals.append(peripheral)
        return peripheral

    def find(self, address: str) -> FakePeripheral | None:
        return next((p for p in self.peripherals if p.address.lower() == address.lower()), None)

    def scanner(self, **kwargs: Any) -> BleakScanner:
        return BleakScanner(backend=FakeScannerBackend, radio=self, **kwargs)

    def client(self, device: BLEDevice | str, **kwargs: Any) -> BleakClient:
        return BleakClient(device, backend=FakeClientBackend, radio=self, **kwargs)

    def check(self) -> None:
        if self.failure is not None:
            raise self.failure()


class FakeScannerBackend(BaseBleakScanner):
    def __init__(
        self,
        detection_callback: AdvertisementDataCallback | None,
        service_uuids: list[str] | None,
        scanning_mode: str = "active",
        *,
        radio: FakeRadio,
        bluez: dict[str, Any] | None = None,
        cb: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(detection_callback, service_uuids)
        self._radio = radio
        self._adapter = (bluez or {}).get("adapter")
        self._timers: dict[int, asyncio.TimerHandle] = {}

    async def start(self) -> None:
        self._radio.scans_started += 1
        self._radio.adapters_used.append(self._adapter)
        self._radio.check()
        self.seen_devices = {}
        loop = asyncio.get_running_loop()
        for peripheral in self._radio.peripherals:
            self._timers[id(peripheral)] = loop.call_later(peripheral.first_advert_after_s, self._advertise, peripheral)

    async def stop(self) -> None:
        for timer in self._timers.values():
            timer.cancel()
        self._timers.clear()

    def _advertise(self, peripheral: FakePeripheral) -> None:
        if peripheral.in_range and not peripheral.connected:
            adv = AdvertisementData(
                local_name=peripheral.name,
                manufacturer_data={},
                service_data={},
                service_uuids=list(peripheral.advertised_uuids),
                tx_power=None,
                rssi=peripheral.rssi,
                platform_data=(),
            )
            if self.is_allowed_uuid(adv.service_uuids):
                device = self.create_or_update_device(
                    peripheral.address, peripheral.address, peripheral.name, peripheral, adv
                )
                self.call_detection_callbacks(device, adv)
        self._timers[id(peripheral)] = asyncio.get_running_loop().call_later(
            peripheral.advertise_every_s, self._advertise, peripheral
        )


class FakeClientBackend(BaseBleakClient):
    def __init__(
        self,
        address_or_ble_device: BLEDevice | str,
        *,
        radio: FakeRadio,
        disconnected_callback: Callable[[], None] | None,
        timeout: float,
        services: set[str] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(address_or_ble_device, disconnected_callback=disconnected_callback, timeout=timeout)
        self._radio = radio
        details = getattr(address_or_ble_device, "details", None)
        self._peripheral = details if isinstance(details, FakePeripheral) else radio.find(self.address)
        self._connected = False
        self._notify: dict[int, NotifyCallback] = {}

    @property
    def name(self) -> str:
        peripheral = self._peripheral
        return (peripheral.name if peripheral and peripheral.name else None) or self.address.replace(":", "-")

    @property
    def mtu_size(self) -> int:
        return 23

    @property
    def is_connected(self) -> bool:
        return self._connected

    async def connect(self, pair: bool, **kwargs: Any) -> None:
        self._radio.check()
        peripheral = self._peripheral
        if peripheral is None or not peripheral.in_range:
            raise BleakDeviceNotFoundError(self.address, f"Device with address {self.address} was not found.")
        peripheral.connect_attempts += 1
        if peripheral.connect_delay_s:
            await asyncio.sleep(peripheral.connect_delay_s)
        if peripheral.refuse_connections > 0:
            peripheral.refuse_connections -= 1
            raise BleakDBusError("org.bluez.Error.Failed", ["le-connection-abort-by-local"])
        if peripheral.client is not None:
            raise BleakDBusError("org.bluez.Error.Failed", ["Software caused connection abort"])
        self.services = self._build_services(peripheral)
        self._connected = True
        peripheral.client = self
        peripheral.connections += 1
        if peripheral.drop_after_connect:
            peripheral.drop_after_connect = False
            peripheral.drop_link()

    @staticmethod
    def _build_services(peripheral: FakePeripheral) -> BleakGATTServiceCollection:
        collection = BleakGATTServiceCollection()
        handle = 1
        for spec in peripheral.services:
            service = BleakGATTService(None, handle, spec.uuid)
            collection.add_service(service)
            handle += 1
            for char_spec in spec.characteristics:
                collection.add_characteristic(
                    BleakGATTCharacteristic(
                        None,
                        handle,
                        char_spec.uuid,
                        list(char_spec.properties),
                        lambda: 20,
                        service,  # type: ignore[arg-type]
                    )
                )
                handle += 2
        return collection

    def on_link_down(self) -> None:
        if not self._connected:
            return
        self._connected = False
        self.services = None
        self._notify.clear()
        if self._peripheral is not None and self._peripheral.client is self:
            self._peripheral.client = None
        if self._disconnected_callback is not None:
            self._disconnected_callback()

    async def disconnect(self) -> None:
        await asyncio.sleep(0)
        self.on_link_down()

    async def pair(self, *args: Any, **kwargs: Any) -> None:
        return None

    async def unpair(self) -> None:
        return None

    def notify_callback_for(self, uuid: str) -> NotifyCallback | None:
        if self.services is None:
            return None
        char = self.services.get_characteristic(uuid)
        return self._notify.get(char.handle) if char is not None else None

    async def read_gatt_char(
        self, characteristic: BleakGATTCharacteristic, *, use_cached: bool = False, **kwargs: Any
    ) -> bytearray:
        if not self._connected:
            raise BleakError("Not connected")
        return bytearray()

    async def read_gatt_descriptor(
        self, descriptor: BleakGATTDescriptor, *, use_cached: bool = False, **kwargs: Any
    ) -> bytearray:
        raise BleakError("descriptors are not simulated")

    async def write_gatt_char(self, characteristic: BleakGATTCharacteristic, data: Any, response: bool) -> None:
        if not self._connected:
            raise BleakError("Not connected")
        peripheral = self._peripheral
        assert peripheral is not None
        await asyncio.sleep(peripheral.write_delay_s)
        if peripheral.fail_writes is not None:
            raise peripheral.fail_writes
        needed = "write" if response else "write-without-response"
        if needed not in characteristic.properties:
            raise BleakGATTProtocolError(0x03)  # Write Not Permitted
        peripheral.writes.append(Write(characteristic.uuid, bytes(data), response))

    async def write_gatt_descriptor(self, descriptor: BleakGATTDescriptor, data: Any) -> None:
        raise BleakError("descriptors are not simulated")

    async def start_notify(
        self, characteristic: BleakGATTCharacteristic, callback: NotifyCallback, **kwargs: Any
    ) -> None:
        if not ({"notify", "indicate"} & set(characteristic.properties)):
            raise BleakError(f"characteristic {characteristic.uuid} does not notify")
        await asyncio.sleep(0)  # the D-Bus round trip, during which the link can go
        self._notify[characteristic.handle] = callback

    async def stop_notify(self, characteristic: BleakGATTCharacteristic) -> None:
        self._notify.pop(characteristic.handle, None)
