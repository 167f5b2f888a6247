"""The daemon in this test's own event loop: audio tracks in sync, stop cuts both, clean close."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from babi.client import request
from babi.config import parse_config
from babi.daemon import Daemon
from babi.events import CodeSent, MotionAborted, MotionStarted, SpeakingFinished, SpeakingStarted
from babi.speech.player import RecordingPlayer
from babi.transport.emulator import EmulatorTransport
from firmware_emulator.emulator import Emulator


@pytest.fixture
async def running(tmp_path: Path):
    config = parse_config('[speech]\nengine = "null"\n', base_dir=tmp_path)
    player = RecordingPlayer()
    transport = EmulatorTransport(Emulator())
    daemon = Daemon(config, socket=tmp_path / "babi.sock", transport=transport, player=player)
    await daemon.start()
    assert daemon.body is not None and await daemon.body.link.wait_connected(5)
    try:
        yield daemon, player, transport
    finally:
        await daemon.close()


async def test_dance_music_starts_with_the_motors_and_stop_cuts_music_motion_and_speech(running, tmp_path) -> None:
    daemon, player, transport = running
    events: list = []
    daemon.bus.add_listener(events.append, MotionStarted, CodeSent, MotionAborted, SpeakingStarted, SpeakingFinished)
    reply = await request(daemon.socket_path, {"type": "say", "text": "Dance please!"})
    assert reply["ok"] and reply["motion"] == "dance" and reply["reply"] == "Okay!"
    await asyncio.sleep(1.0)
    started = next(e for e in events if isinstance(e, MotionStarted))
    assert player.records[0].path.name == "dance.wav"
    assert abs(player.records[0].started - started.t) < 0.01
    assert any(isinstance(e, SpeakingStarted) and e.text == "Okay!" for e in events)
    stop = await request(daemon.socket_path, {"type": "say", "text": "stop"})
    assert stop["ok"] and stop["command"] == "stop"
    assert player.records[0].stopped and player.records[0].ended is not None
    assert str(transport.emulator.frames[-1][1]) == "00000+"
    assert any(isinstance(e, MotionAborted) for e in events)


async def test_close_mid_motion_stops_the_motors_and_removes_the_socket(tmp_path: Path) -> None:
    config = parse_config('[speech]\nengine = "null"\n', base_dir=tmp_path)
    transport = EmulatorTransport(Emulator())
    daemon = Daemon(config, socket=tmp_path / "babi.sock", transport=transport, player=RecordingPlayer())
    await daemon.start()
    await request(daemon.socket_path, {"type": "say", "text": "turn around"})
    await asyncio.sleep(0.3)
    assert str(transport.emulator.frames[-1][1]) == "01200+"
    await daemon.close()
    assert str(transport.emulator.frames[-1][1]) == "00000+"
    assert not (tmp_path / "babi.sock").exists()


async def test_a_long_lived_task_that_dies_ends_the_daemon_with_exit_code_1(tmp_path: Path) -> None:
    """Every long-lived task is watched the same way: one that dies shuts the daemon down in
    order (motors stopped, socket removed) and `babi run` exits 1, so systemd restarts it."""
    config = parse_config('[speech]\nengine = "null"\n', base_dir=tmp_path)
    transport = EmulatorTransport(Emulator())
    daemon = Daemon(config, socket=tmp_path / "babi.sock", transport=transport, player=RecordingPlayer())
    runner = asyncio.create_task(daemon.run())
    async with asyncio.timeout(10):
        while daemon.control is None or not (tmp_path / "babi.sock").exists():
            await asyncio.sleep(0.01)
    await request(daemon.socket_path, {"type": "say", "text": "turn around"})
    await asyncio.sleep(0.3)

    async def broken_stage() -> None:
        raise RuntimeError("a stage's bug")

    daemon.tasks.spawn(broken_stage(), "broken")
    async with asyncio.timeout(10):
        await runner
    assert daemon.exit_code == 1
    assert str(transport.emulator.frames[-1][1]) == "00000+"
    assert not (tmp_path / "babi.sock").exists()
