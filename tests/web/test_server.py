"""The web server inside a daemon that runs in this test's loop: the API is the control
socket's, the event stream carries the bus, bad input gets errors, slow clients cost nothing."""

from __future__ import annotations

import asyncio
import base64
import json
import logging
import os
import socket
import time
from pathlib import Path

import aiohttp
import pytest
from aiohttp import web

from babi.client import request
from babi.config import WebConfig, parse_config
from babi.daemon import Daemon
from babi.events import UtteranceHeard
from babi.speech.player import RecordingPlayer
from babi.transport.emulator import EmulatorTransport
from babi.web.server import WebServer
from firmware_emulator.emulator import Emulator


async def start(tmp_path: Path, web_config: str = "") -> Daemon:
    config = parse_config(
        '[daemon]\nstate_dir = "state"\n[speech]\nengine = "null"\n[web]\nport = 0\n'
        + web_config
        + '[face]\nneutral = "sadness"\n',
        base_dir=tmp_path,
    )
    daemon = Daemon(
        config, socket=tmp_path / "babi.sock", transport=EmulatorTransport(Emulator()), player=RecordingPlayer()
    )
    await daemon.start()
    assert daemon.body is not None and await daemon.body.link.wait_connected(5)
    return daemon


@pytest.fixture
async def daemon(tmp_path: Path):
    daemon = await start(tmp_path)
    try:
        yield daemon
    finally:
        await daemon.close()


def url(daemon: Daemon, path: str = "") -> str:
    assert daemon.web is not None and daemon.web.url is not None
    return daemon.web.url + path


async def messages_until(ws: aiohttp.ClientWebSocketResponse, done, timeout: float = 10.0) -> list[dict]:
    """Messages from `ws` until `done(messages)` is true (bounded by `timeout`)."""
    got: list[dict] = []
    async with asyncio.timeout(timeout):
        while not done(got):
            message = await ws.receive()
            assert message.type == aiohttp.WSMsgType.TEXT, message
            got.append(json.loads(message.data))
    return got


async def test_the_api_answers_as_the_control_socket_does(daemon: Daemon) -> None:
    async with aiohttp.ClientSession() as http:
        async with http.post(url(daemon, "api/say"), json={"text": "Are you happy?"}) as response:
            assert response.status == 200
            by_web = await response.json()
        by_socket = await request(daemon.socket_path, {"type": "say", "text": "Are you happy?"})
        assert by_web.keys() == by_socket.keys()
        assert {k: v for k, v in by_web.items() if k != "timings_ms"} == {
            k: v for k, v in by_socket.items() if k != "timings_ms"
        }
        async with http.get(url(daemon, "api/status")) as response:
            status = await response.json()
        socket_status = await request(daemon.socket_path, {"type": "status"})
        assert status.keys() == socket_status.keys() and status["ok"] is True
        assert status["web"]["state"] == "serving" and status["web"]["url"] == daemon.web.url

        async with http.post(url(daemon, "api/motion"), json={"name": "rotation"}) as response:
            assert (await response.json()) == {"ok": True, "motion": "rotation", "duration_ms": 2000}
        await asyncio.sleep(0.3)
        assert daemon.body.status()["motion"] == "rotation"
        async with http.post(url(daemon, "api/stop")) as response:
            assert (await response.json()) == {"ok": True, "stopped": True}
        assert daemon.body.status()["motion"] is None
        assert str(daemon.body.transport.emulator.frames[-1][1]) == "00000+"


@pytest.mark.parametrize(
    ("path", "body", "headers", "status", "error"),
    [
        ("api/say", b'{"text": "open"', {"Content-Type": "application/json"}, 400, "not a JSON request"),
        ("api/say", b"[1, 2]", {"Content-Type": "application/json"}, 400, "must be a JSON object"),
        ("api/say", b"{}", {"Content-Type": "application/json"}, 400, "needs a non-empty string 'text'"),
        ("api/say", b'{"text": "open"}', {"Content-Type": "text/plain"}, 415, "send JSON"),
        ("api/say", b"\xff\xfe", {"Content-Type": "application/json"}, 400, "not a JSON request"),
        ("api/say", b"[" * 1000 + b"]" * 1000, {"Content-Type": "application/json"}, 400, "nested too deeply"),
        ("api/say", b'{"text": ' + b"9" * 5000 + b"}", {"Content-Type": "application/json"}, 400, "5000 digits"),
        ("api/listen", b'{"path": "/etc/passwd"}', {"Content-Type": "application/json"}, 404, "no such request"),
        ("api/fly", b"{}", {"Content-Type": "application/json"}, 404, "no such request 'fly'"),
        ("api/motion", b'{"name": "fly"}', {"Content-Type": "application/json"}, 400, "no motion named 'fly'"),
        ("api/say", b'{"text": "' + b"a" * 70_000 + b'"}', {"Content-Type": "application/json"}, 413, ""),
    ],
)
async def test_bad_requests_get_clear_errors_and_the_daemon_carries_on(
    daemon: Daemon, path: str, body: bytes, headers: dict, status: int, error: str
) -> None:
    async with aiohttp.ClientSession() as http:
        async with http.post(url(daemon, path), data=body, headers=headers) as response:
            assert response.status == status
            if error:
                reply = await response.json()
                assert reply["ok"] is False and error in reply["error"]
        async with http.post(url(daemon, "api/say"), json={"text": "open"}) as response:
            assert (await response.json())["reply"] == "Hello, I am BaBi."


async def test_garbage_on_the_websocket_gets_an_error_and_the_daemon_lives(daemon: Daemon) -> None:
    async with aiohttp.ClientSession() as http, http.ws_connect(url(daemon, "events?body=0")) as ws:
        [hello] = await messages_until(ws, lambda got: got)
        assert hello["type"] == "hello" and hello["status"]["ok"] is True
        cases = [
            ("not json", "not a JSON request"),
            ("[1, 2]", "must be a JSON object"),
            ("[" * 1000 + "]" * 1000, "nested too deeply"),
            ('{"type": "say", "text": ' + "9" * 5000 + "}", "5000 digits"),
            ('{"type": "fly"}', "unknown request type 'fly' (known: say, stop, status, motion)"),
            ('{"type": "listen", "path": "/etc/passwd"}', "unknown request type 'listen'"),
            ('{"type": "say", "id": 3}', "needs a non-empty string 'text'"),
            ('{"type": "motion", "name": 7, "id": 4}', "needs a non-empty string 'name'"),
        ]
        for text, error in cases:
            await ws.send_str(text)
            reply = (await messages_until(ws, lambda got: got and got[-1]["type"] in ("error", "response")))[-1]
            assert reply["ok"] is False and error in reply["error"], text
        await ws.send_bytes(b"\x00\x01")
        reply = (await messages_until(ws, lambda got: got and got[-1]["type"] == "error"))[-1]
        assert "binary frames" in reply["error"]
        await ws.send_str(json.dumps({"type": "say", "text": "open", "id": 7}))
        reply = (await messages_until(ws, lambda got: got and got[-1]["type"] == "response"))[-1]
        assert reply["id"] == 7 and reply["ok"] is True and reply["reply"] == "Hello, I am BaBi."
    async with aiohttp.ClientSession() as http, http.ws_connect(url(daemon, "events?body=0")) as ws:
        await messages_until(ws, lambda got: got)
        await ws.send_str('{"type": "say", "text": "' + "a" * 70_000 + '"}')  # over 64 KiB
        async with asyncio.timeout(5):
            closed = await ws.receive()
            while closed.type == aiohttp.WSMsgType.TEXT:  # events of the "open" still on their way
                closed = await ws.receive()
        assert closed.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.CLOSING)
        assert ws.close_code == aiohttp.WSCloseCode.MESSAGE_TOO_BIG
    assert (await request(daemon.socket_path, {"type": "say", "text": "open"}))["ok"] is True


async def test_stop_on_the_websocket_does_not_wait_behind_a_slow_request(daemon: Daemon) -> None:
    async with aiohttp.ClientSession() as http, http.ws_connect(url(daemon, "events?body=0")) as ws:
        await messages_until(ws, lambda got: got)
        await ws.send_str(json.dumps({"type": "say", "text": "dance", "id": 1}))
        await messages_until(ws, lambda got: any(m["type"] == "motion_started" for m in got))
        t0 = time.monotonic()
        await ws.send_str(json.dumps({"type": "stop", "id": 2}))
        got = await messages_until(ws, lambda got: any(m.get("id") == 2 for m in got))
        assert time.monotonic() - t0 < 0.5
        assert any(m["type"] == "motion_aborted" for m in got)
        assert str(daemon.body.transport.emulator.frames[-1][1]) == "00000+"


async def test_the_event_stream_carries_every_stage_of_an_utterance(daemon: Daemon) -> None:
    async with aiohttp.ClientSession() as http, http.ws_connect(url(daemon, "events")) as ws:
        await messages_until(ws, lambda got: got)
        await request(daemon.socket_path, {"type": "say", "text": "Are you happy?"})
        got = await messages_until(ws, lambda got: any(m["type"] == "speaking_finished" for m in got))
        got += await messages_until(ws, lambda more: any(m["type"] == "face" and not m["speaking"] for m in more))
        kinds = [m["type"] for m in got if m["type"] != "body"]
        for earlier, later in [
            ("heard", "intent"),
            ("intent", "reply"),
            ("reply", "speaking_started"),
            ("speaking_started", "speaking_finished"),
        ]:
            assert kinds.index(earlier) < kinds.index(later), kinds
        heard = next(m for m in got if m["type"] == "heard")
        assert heard["text"] == "Are you happy?" and heard["source"] == "socket"
        assert isinstance(heard["t"], float) and abs(heard["wall"] - time.time()) < 10
        reply = next(m for m in got if m["type"] == "reply")
        assert reply["emotion"] == "pleasure" and reply["intent"] == "chat"
        faces = [m for m in got if m["type"] == "face"]
        assert faces[0]["emotion"] == "pleasure" and faces[0]["genes"] == list(
            daemon.face.designs["pleasure"].genes.values
        )
        assert faces[-1]["emotion"] == "sadness" and faces[-1]["speaking"] is False  # back to neutral
        utterances = [m for m in got if m["type"] == "utterance"]
        assert utterances[-1]["text"] == "Are you happy?" and utterances[-1]["reply"] == "I am very happy to meet you."

        await request(daemon.socket_path, {"type": "say", "text": "come on"})
        got = await messages_until(ws, lambda got: any(m["type"] == "motion_finished" for m in got))
        codes = [m["code"] for m in got if m["type"] == "code_sent"]
        assert codes[:2] == ["01000+", "00100+"]  # thesis Fig. 37
        bodies = [m for m in got if m["type"] == "body"]
        assert len(bodies) > 20 and bodies[-1]["source"] == "emulator"
        assert bodies[-1]["x_m"] != bodies[0]["x_m"] and set(bodies[-1]["motors"]) == {
            "camera_lift",
            "left_wheel",
            "right_wheel",
            "lower_joint",
            "upper_joint",
        }


async def test_a_client_that_does_not_read_costs_the_others_nothing(tmp_path: Path) -> None:
    daemon = await start(tmp_path, "client_queue = 8\nsend_timeout_s = 0.5\n")
    assert daemon.web is not None
    port = int(daemon.web.url.rsplit(":", 1)[1].strip("/"))
    slow = socket.socket()
    slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    slow.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    slow.sendall(
        f"GET /events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    try:
        async with aiohttp.ClientSession() as http, http.ws_connect(url(daemon, "events?body=0")) as ws:
            await messages_until(ws, lambda got: got)
            deadline = time.monotonic() + 10
            while len(daemon.web.clients) < 2 and time.monotonic() < deadline:
                await asyncio.sleep(0.01)
            slow_client = next(c for c in daemon.web.clients if c.peer == f"127.0.0.1:{slow.getsockname()[1]}")
            loop = asyncio.get_running_loop()
            big = "x" * 20_000
            lags = []
            for i in range(600):  # 12 MB of events for each client, more than the socket buffers hold
                daemon.bus.publish(UtteranceHeard(t=loop.time(), text=big, source=f"flood {i}"))
                t0 = time.monotonic()
                await asyncio.sleep(0)
                lags.append(time.monotonic() - t0)
            daemon.bus.publish(UtteranceHeard(t=loop.time(), text="last", source="flood"))
            t0 = time.monotonic()
            await messages_until(ws, lambda got: any(m.get("text") == "last" for m in got), timeout=20)
            assert time.monotonic() - t0 < 5, "the reading client waited for the one that does not read"
            assert max(lags) < 0.2  # publishing never waited for a client
            assert slow_client.dropped > 0  # its oldest messages went, not the loop's time
            deadline = time.monotonic() + 10
            while not slow_client.closed and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            assert slow_client.closed and len(daemon.web.clients) == 1  # then it was let go
            assert (await request(daemon.socket_path, {"type": "say", "text": "open"}))["ok"] is True
    finally:
        slow.close()
        await daemon.close()


async def test_connections_beyond_max_clients_are_refused(tmp_path: Path) -> None:
    daemon = await start(tmp_path, "max_clients = 2\n")
    try:
        async with aiohttp.ClientSession() as http:
            async with http.ws_connect(url(daemon, "events")) as one, http.ws_connect(url(daemon, "events")) as two:
                await messages_until(one, lambda got: got)
                await messages_until(two, lambda got: got)
                with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                    await http.ws_connect(url(daemon, "events"))
                assert refused.value.status == 503
            deadline = time.monotonic() + 5
            while daemon.web is not None and len(daemon.web.clients) and time.monotonic() < deadline:
                await asyncio.sleep(0.02)
            async with http.ws_connect(url(daemon, "events")) as three:
                assert (await messages_until(three, lambda got: got))[0]["type"] == "hello"
    finally:
        await daemon.close()


async def test_a_port_in_use_leaves_the_web_off_and_the_daemon_running(tmp_path: Path, caplog) -> None:
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    caplog.set_level(logging.ERROR, logger="babi.web.server")
    config = parse_config(
        f'[daemon]\nstate_dir = "state"\n[speech]\nengine = "null"\n[web]\nport = {port}\n', base_dir=tmp_path
    )
    daemon = Daemon(
        config, socket=tmp_path / "babi.sock", transport=EmulatorTransport(Emulator()), player=RecordingPlayer()
    )
    try:
        await daemon.start()
        status = await request(daemon.socket_path, {"type": "status"})
        assert status["web"]["state"] == "off" and "port is in use" in status["web"]["error"]
        assert f"127.0.0.1:{port}" in status["web"]["error"]
        assert any("runs on without the web pages" in r.getMessage() for r in caplog.records)
        assert (await request(daemon.socket_path, {"type": "say", "text": "open"}))["ok"] is True
    finally:
        await daemon.close()
        taken.close()


async def test_the_design_studio_mounts_behind_the_same_checks(daemon: Daemon) -> None:
    async def hello(request: web.Request) -> web.Response:
        return web.Response(text="studio")

    async def save(request: web.Request) -> web.Response:
        return web.json_response({"saved": True})

    studio = web.Application()
    studio.router.add_get("/", hello)
    studio.router.add_post("/save", save)
    server = WebServer(WebConfig(port=0), daemon.bus, daemon.handlers(), studio=studio)
    await server.start()
    try:
        base = server.url
        async with aiohttp.ClientSession() as http:
            async with http.get(f"{base}design/") as response:
                assert response.status == 200 and await response.text() == "studio"
                assert "default-src 'self'" in response.headers["Content-Security-Policy"]
            async with http.get(f"{base}design/", headers={"Host": "evil.example"}) as response:
                assert response.status == 403
            async with http.post(f"{base}design/save", headers={"Origin": "http://evil.example"}) as response:
                assert response.status == 403
            async with http.post(f"{base}design/save", headers={"Origin": base.rstrip("/")}) as response:
                assert response.status == 200
    finally:
        await server.close()
    # the daemon's own web server mounts the real studio (babi.design.studio)
    async with aiohttp.ClientSession() as http, http.get(url(daemon, "design/")) as response:
        assert response.status == 200 and "babi design studio" in await response.text()


async def test_closing_the_daemon_closes_its_event_streams(tmp_path: Path) -> None:
    daemon = await start(tmp_path)
    async with aiohttp.ClientSession() as http, http.ws_connect(url(daemon, "events")) as ws:
        await messages_until(ws, lambda got: got)
        closing = asyncio.create_task(daemon.close())
        async with asyncio.timeout(10):
            while (await ws.receive()).type == aiohttp.WSMsgType.TEXT:
                pass
        await asyncio.wait_for(closing, 10)
        assert ws.closed
