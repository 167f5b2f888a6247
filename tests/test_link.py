"""Link supervision: drops are seen at once, motion aborts, reconnect sends 00000+ first."""

from __future__ import annotations

import asyncio
import json
import random
import time
from pathlib import Path

import pytest

from babi.body import Body
from babi.errors import LinkLostError
from babi.events import CodeSent, EventBus, LinkStateChanged
from babi.link import Backoff
from babi.motions import MotionLibrary
from babi.scheduler import Outcome, SchedulerConfig
from babi.transport.emulator import EmulatorTransport
from firmware_emulator.emulator import Emulator
from tests.conftest import babi, start_daemon, start_emulator

LIB = MotionLibrary.builtin()


def test_backoff_grows_is_capped_and_jittered() -> None:
    backoff = Backoff(initial_s=0.5, max_s=30, jitter=0.2)
    rng = random.Random(1)
    delays = [backoff.delay(n, rng) for n in range(12)]
    assert 0.4 <= delays[0] <= 0.6 and 0.8 <= delays[1] <= 1.2
    assert all(24 <= d <= 36 for d in delays[8:])
    assert len({round(d, 6) for d in delays[8:]}) > 1


@pytest.mark.looptime
async def test_one_hundred_drops_mid_motion_all_survived() -> None:
    class CountingTransport(EmulatorTransport):
        attempts_while_down = 0

        async def send(self, code):
            if not self.is_connected:
                CountingTransport.attempts_while_down += 1
            await super().send(code)

    emulator = Emulator(watchdog_s=2.0)
    transport = CountingTransport(emulator)
    bus = EventBus()
    body = Body(
        transport,
        LIB,
        bus,
        scheduler_config=SchedulerConfig(spin_s=0),
        backoff=Backoff(initial_s=0.2, max_s=2.0),
        rng=random.Random(7),
    )
    states: list[str] = []
    sent_while_down: list[CodeSent] = []
    bus.add_listener(lambda e: states.append(e.state), LinkStateChanged)
    bus.add_listener(lambda e: sent_while_down.append(e) if states and states[-1] != "connected" else None, CodeSent)
    rng = random.Random(42)
    await body.start()
    assert await body.link.wait_connected(5)
    survived = 0
    for cycle in range(100):
        run = await body.play_motion(rng.choice(["dance", "open", "rotation", "come_on"]))
        await asyncio.sleep(rng.uniform(0.05, 1.5))
        frames_before = len(emulator.frames)
        transport.refuse(rng.randint(0, 3))
        transport.drop(LinkLostError(f"fault {cycle}"))
        result = await run.wait()
        assert result.outcome is Outcome.ABORTED and "link lost" in result.reason
        assert await body.link.wait_connected(30)
        # The first code after the reconnect is the stop, and the body is stopped.
        assert str(emulator.frames[frames_before][1]) == "00000+"
        assert emulator.motors.is_stop
        after = await body.play_motion("close")
        assert (await after.wait()).outcome is Outcome.FINISHED
        survived += 1
    assert survived == 100
    # Nothing tried to write while the link was down; between "lost" and "connected" the
    # only codes are the supervisor's own stop right after each reconnect.
    assert CountingTransport.attempts_while_down == 0
    assert len(sent_while_down) == 101  # the first connect and 100 reconnects
    assert all(e.code.is_stop and e.run_id is None for e in sent_while_down)
    assert body.link.reconnects == 100
    await body.close()


async def test_serial_link_pulled_and_back_reconnects_with_stop_first(tmp_path: Path) -> None:
    link = tmp_path / "babi-tty"
    first = start_emulator(tmp_path / "a.jsonl", "--link", str(link))
    from babi.transport.serial import SerialTransport

    transport = SerialTransport(str(link))
    bus = EventBus()
    body = Body(transport, LIB, bus, backoff=Backoff(initial_s=0.1, max_s=0.5))
    states: list[tuple[float, str]] = []
    bus.add_listener(lambda e: states.append((time.monotonic(), e.state)), LinkStateChanged)
    await body.start()
    try:
        assert await body.link.wait_connected(5)
        run = await body.play_motion("dance")
        await asyncio.sleep(1.0)
        first.stop()  # the adapter is pulled mid-dance
        t_pulled = time.monotonic()
        result = await asyncio.wait_for(run.wait(), 5)
        assert result.outcome is Outcome.ABORTED
        lost_at = [t for t, s in states if s == "lost"]
        assert lost_at and lost_at[0] - t_pulled < 0.5
        assert not body.body_connected
        second = start_emulator(tmp_path / "b.jsonl", "--link", str(link))
        t_back = time.monotonic()
        try:
            assert await body.link.wait_connected(10)
            await asyncio.sleep(0.2)
            frames = second.frames()
            assert frames and frames[0]["code"] == "00000+"
            assert frames[0]["mono"] - t_back < 2.0
            again = await body.play_motion("come_on")
            assert (await again.wait()).outcome is Outcome.FINISHED
            await asyncio.sleep(0.1)
            assert [f["code"] for f in second.frames()] == ["00000+", "01000+", "00100+", "00000+"]
            # Pulled while idle: seen at once too (a hang-up on the fd), not at the next command.
            states.clear()
            second.stop()
            t_pulled = time.monotonic()
            await asyncio.sleep(0.5)
            assert [s for _, s in states][:1] == ["lost"] and states[0][0] - t_pulled < 0.5
        finally:
            second.stop()
    finally:
        await body.close()


def test_daemon_answers_body_not_connected_and_status_says_why(tmp_path: Path) -> None:
    daemon = start_daemon(tmp_path, "--port", str(tmp_path / "no-such-tty"), wait_connected=False)
    try:
        reply = json.loads(daemon.say("open", "--json").stdout)
        assert reply["ok"] and reply["reply"] == "My body is not connected." and reply["motion"] is None
        chat = json.loads(daemon.say("Are you happy?", "--json").stdout)
        assert chat["reply"] == "I am very happy to meet you."
        status = json.loads(babi("status", "--json", "--socket", str(daemon.socket)).stdout)
        link = status["body"]["link"]
        assert link["state"] == "connecting" and "no such device" in link["detail"]
        text = babi("status", "--socket", str(daemon.socket)).stdout
        assert "connecting" in text and "transport.serial.port" in text
        assert daemon.proc.poll() is None
    finally:
        daemon.stop()


async def test_ble_link_dropped_mid_dance_refuses_then_reconnects_with_stop_first() -> None:
    from babi.config import BleConfig
    from babi.transport.ble import BleTransport
    from tests.transport.ble.fake_bleak import FakePeripheral, FakeRadio

    radio = FakeRadio()
    robot = radio.add(FakePeripheral("C8:FD:19:4A:0B:11", "HMSoft"))
    transport = BleTransport(
        BleConfig(address=robot.address, scan_timeout_s=0.5), scanner_factory=radio.scanner, client_factory=radio.client
    )
    bus = EventBus()
    states: list[str] = []
    bus.add_listener(lambda e: states.append(e.state), LinkStateChanged)
    body = Body(transport, LIB, bus, backoff=Backoff(initial_s=0.05, max_s=0.2))
    await body.start()
    try:
        assert await body.link.wait_connected(5)
        run = await body.play_motion("dance")
        await asyncio.sleep(0.6)
        written_before = len(robot.writes)
        robot.refuse_connections = 3  # it comes back, but the first three attempts fail
        robot.drop_link()
        result = await asyncio.wait_for(run.wait(), 2)
        assert result.outcome is Outcome.ABORTED and "link lost" in result.reason
        assert await body.link.wait_connected(10)
        assert robot.connect_attempts >= 4
        after_reconnect = robot.writes[written_before:]
        assert after_reconnect[0].data == b"00000+"
        assert "lost" in states and states[-1] == "connected"
        again = await body.play_motion("close")
        assert (await again.wait()).outcome is Outcome.FINISHED
        assert [w.data for w in robot.writes[-3:]] == [b"00020+", b"00001+", b"00000+"]
    finally:
        await body.close()


@pytest.mark.looptime
async def test_a_transport_that_fails_with_a_foreign_error_is_retried_not_abandoned() -> None:
    """A plugin transport's open() raising something other than TransportError (a bug, or a
    library's own error) used to end the link task silently: now it is logged and retried."""

    class Flaky(EmulatorTransport):
        failures = 3

        async def open(self) -> None:
            if Flaky.failures:
                Flaky.failures -= 1
                raise KeyError("plugin bug")
            await super().open()

    transport = Flaky(Emulator(watchdog_s=2.0))
    body = Body(transport, LIB, EventBus(), scheduler_config=SchedulerConfig(spin_s=0), backoff=Backoff(0.1, 0.5, 0))
    await body.start()
    try:
        assert await body.link.wait_connected(10)
        assert Flaky.failures == 0 and body.body_connected
        run = await body.play_motion("close")
        assert (await run.wait()).outcome is Outcome.FINISHED
    finally:
        await body.close()
