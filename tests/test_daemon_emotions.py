"""Designed emotions through the running daemon on the emulator, in real time: they move the
body only when it is open, and end with the joints where they began, however often."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from pathlib import Path

import aiohttp
import pytest
from aiohttp import web

from babi.client import request
from babi.config import parse_config
from babi.daemon import Daemon
from babi.speech.player import RecordingPlayer
from babi.transport.emulator import EmulatorTransport
from firmware_emulator.emulator import Emulator

ASKED = {
    "pleasure": "Are you happy?",
    "anger": "I hate you!",
    "surprise": "Guess what!",
    "sadness": "What is the capital of Atlantis?",
}


@pytest.fixture
async def running(tmp_path: Path) -> AsyncIterator[tuple[Daemon, EmulatorTransport]]:
    config = parse_config(
        f'[speech]\nengine = "null"\n[daemon]\nstate_dir = "{tmp_path / "state"}"\n'
        f'[face]\ndesigns_dir = "{tmp_path / "designs"}"\n',
        base_dir=tmp_path,
    )
    transport = EmulatorTransport(Emulator())
    daemon = Daemon(config, socket=tmp_path / "babi.sock", transport=transport, player=RecordingPlayer())
    await daemon.start()
    assert daemon.body is not None and await daemon.body.link.wait_connected(5)
    try:
        yield daemon, transport
    finally:
        await daemon.close()


async def say(daemon: Daemon, text: str) -> dict:  # type: ignore[type-arg]
    reply = await request(daemon.socket_path, {"type": "say", "text": text})
    assert reply["ok"], reply
    return reply


async def idle(daemon: Daemon, timeout: float = 15.0) -> None:
    assert daemon.body is not None
    async with asyncio.timeout(timeout):
        await asyncio.sleep(0.05)
        while daemon.body.busy:
            await asyncio.sleep(0.02)


def joints(transport: EmulatorTransport) -> tuple[float, float]:
    state = transport.state()
    return state["lower_joint_deg"], state["upper_joint_deg"]  # type: ignore[return-value]


async def test_emotions_never_move_a_closed_body_and_leave_an_open_one_where_it_was(running) -> None:  # type: ignore[no-untyped-def]
    daemon, transport = running
    assert daemon.config.face.play_motion is True  # the default
    for emotion, question in ASKED.items():
        reply = await say(daemon, question)
        assert reply["emotion"] == emotion and reply["motion"] is None, reply  # skipped: closed
    await asyncio.sleep(0.3)
    assert joints(transport) == (0.0, 0.0) and transport.state()["form"] == "closed"
    assert all(str(code) == "00000+" for _, code in transport.emulator.frames)

    assert (await say(daemon, "open"))["motion"] == "open"
    await idle(daemon)
    assert daemon.body is not None and daemon.body.is_open()
    start = joints(transport)
    assert start == pytest.approx((30.0, 90.0), abs=2.0)
    swings = []
    for _ in range(3):
        for emotion, question in ASKED.items():
            reply = await say(daemon, question)
            assert reply["motion"] == f"emotion_{emotion}", reply
            lowest = joints(transport)
            async with asyncio.timeout(15):
                await asyncio.sleep(0.05)
                while daemon.body.busy:
                    now = joints(transport)
                    lowest = (min(lowest[0], now[0]), min(lowest[1], now[1]))
                    await asyncio.sleep(0.02)
            swings.append(lowest)
            assert joints(transport) == pytest.approx(start, abs=1.0), f"{emotion} left the joints elsewhere"
    assert any(s[1] < start[1] - 10 for s in swings)  # they did swing
    assert transport.state()["form"] == "open"


async def test_the_studio_on_the_daemon_plays_on_its_body_and_saves_a_design_it_uses(running) -> None:  # type: ignore[no-untyped-def]
    daemon, transport = running
    root = web.Application()
    root.add_subapp("/design/", daemon.studio_app())
    runner = web.AppRunner(root, shutdown_timeout=0.2)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    base = f"http://127.0.0.1:{runner.addresses[0][1]}/design/api/session/surprise/"
    try:
        async with aiohttp.ClientSession() as http:
            genes = [9, 5, 9, 5, 5, 9, 3, 9, 3, 9]
            async with http.post(base + "play", json={"genes": genes}) as r:
                assert r.status == 400 and "not open" in (await r.json())["error"]
            await say(daemon, "open")
            await idle(daemon)
            start = joints(transport)
            async with http.post(base + "play", json={"genes": genes}) as r:
                assert r.status == 200
            await idle(daemon)
            assert joints(transport) == pytest.approx(start, abs=1.0)
            async with http.post(base + "save", json={"genes": genes}) as r:
                assert (await r.json())["result"]["name"] == "surprise"
        assert daemon.face is not None and list(daemon.face.designs["surprise"].genes.values) == genes
        reply = await say(daemon, "Guess what!")
        assert reply["motion"] == "emotion_surprise"
        timeline = daemon.body.motions["emotion_surprise"].timeline()  # type: ignore[union-attr]
        assert timeline == daemon.face.designs["surprise"].motion().timeline()
        await idle(daemon)
        assert joints(transport) == pytest.approx(start, abs=1.0)
    finally:
        await runner.cleanup()
