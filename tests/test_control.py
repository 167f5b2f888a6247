"""The control socket in-process, over a real Unix socket: every line gets exactly one answer."""

from __future__ import annotations

import asyncio
import json
import os
import socket
import stat
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from babi.control import ControlError, ControlServer, SocketInUseError, decode_request, dispatch


async def _echo(request: dict[str, Any]) -> dict[str, Any]:
    return {"echo": request.get("text")}


async def _slow(request: dict[str, Any]) -> dict[str, Any]:
    await asyncio.sleep(float(request.get("s", 0.2)))
    return {}


HANDLERS = {"echo": _echo, "slow": _slow}


@pytest.fixture
async def server(tmp_path: Path) -> AsyncIterator[ControlServer]:
    control = ControlServer(tmp_path / "c.sock", HANDLERS, max_connections=4, idle_timeout_s=0.5)
    await control.start()
    try:
        yield control
    finally:
        await control.close()


async def exchange(path: Path, data: bytes, *, lines: int, timeout: float = 5.0) -> list[dict[str, Any]]:
    """Send `data`, read until `lines` answers came (or the server closed), in bounded time."""
    reader, writer = await asyncio.open_unix_connection(str(path), limit=1 << 20)
    try:
        writer.write(data)
        await writer.drain()
        answers = []
        async with asyncio.timeout(timeout):
            while len(answers) < lines:
                line = await reader.readline()
                if not line:
                    break
                answers.append(json.loads(line))
        return answers
    finally:
        writer.close()


async def test_every_line_gets_exactly_one_answer_whatever_it_holds(server: ControlServer) -> None:
    lines = [
        b"[" * 1000 + b"]" * 1000,  # RecursionError in json before
        b'{"type": "echo", "text": ' + b"9" * 5000 + b"}",  # int over 4300 digits: ValueError before
        b"",
        b"   \r",
        b'{"type": "echo", "text": NaN}',
        b'{"type": "echo", "text": 1e999}',
        b'{"type": "echo", "text": "\\ud800"}',
        b"\xff\xfe\x00",
        b'{"type": ' + b"7" * 400 + b"}",
        b'{"type": "fly"}',
        b'{"type": "echo", "text": "hello"}',
        b'{"a": {"b": ' * 200 + b"1" + b"}}" * 200,
    ]
    answers = await exchange(server.path, b"\n".join(lines) + b"\n", lines=len(lines))
    assert len(answers) == len(lines)
    assert [a["ok"] for a in answers] == [False] * 6 + [True, False, False, False, True, False]
    assert "nested too deeply" in answers[0]["error"]
    assert "5000 digits" in answers[1]["error"]
    assert "empty request" in answers[2]["error"] and "empty request" in answers[3]["error"]
    assert "NaN" in answers[4]["error"]
    assert answers[6]["echo"] == "\ud800"  # the escape survives as an escape
    assert answers[10]["echo"] == "hello"
    # Nothing more comes: one answer per line, not one per error.
    more = await exchange(server.path, b'{"type": "echo", "text": "again"}\n', lines=2, timeout=1.0)
    assert [a.get("echo") for a in more] == ["again"]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300) | st.text(max_size=200).map(str.encode))
def test_decode_request_returns_an_object_or_raises_control_error(data: bytes) -> None:
    try:
        request = decode_request(data)
    except ControlError as exc:
        assert str(exc)
    else:
        assert isinstance(request, dict)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.text(),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=20,
)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["type", "text", "name", "path", "x"]), json_values, max_size=4))
async def test_dispatch_answers_any_object_with_ok_and_serializable_json(request: dict[str, Any]) -> None:
    reply = await dispatch(HANDLERS, request)
    assert reply["ok"] in (True, False)
    json.dumps(reply)


async def test_idle_and_unfinished_connections_are_closed(server: ControlServer) -> None:
    reader, writer = await asyncio.open_unix_connection(str(server.path))
    async with asyncio.timeout(3):
        assert await reader.read() == b""  # closed by the server after idle_timeout_s, no answer
    writer.close()
    answers = await exchange(server.path, b'{"type": "echo", "te', lines=1, timeout=3)
    assert answers[0]["ok"] is False and "did not end" in answers[0]["error"]


async def test_connections_beyond_the_cap_are_answered_busy_and_served_again_later(server: ControlServer) -> None:
    held = [await asyncio.open_unix_connection(str(server.path)) for _ in range(4)]
    await asyncio.sleep(0.05)
    answers = await exchange(server.path, b'{"type": "echo", "text": "x"}\n', lines=1)
    assert answers[0]["ok"] is False and "busy" in answers[0]["error"] and "max_connections" in answers[0]["error"]
    assert server.refused >= 1
    for _, writer in held:
        writer.close()
    await asyncio.sleep(0.1)
    answers = await exchange(server.path, b'{"type": "echo", "text": "x"}\n', lines=1)
    assert answers == [{"ok": True, "echo": "x"}]


async def test_a_client_that_writes_after_the_busy_answer_still_reads_it(server: ControlServer) -> None:
    held = [await asyncio.open_unix_connection(str(server.path)) for _ in range(4)]
    await asyncio.sleep(0.05)
    reader, writer = await asyncio.open_unix_connection(str(server.path))
    async with asyncio.timeout(3):
        first = await reader.readline()  # the answer arrives before the request is written
        writer.write(b'{"type": "echo", "text": "x"}\n')
        await writer.drain()  # no broken pipe: the refused connection is not closed at once
        assert await reader.read() == b""
    writer.close()
    assert b"busy" in first and b"max_connections" in first
    for _, held_writer in held:
        held_writer.close()


async def test_a_second_server_leaves_the_first_ones_socket_alone(server: ControlServer) -> None:
    before = os.lstat(server.path)
    second = ControlServer(server.path, HANDLERS)
    with pytest.raises(SocketInUseError) as refused:
        await second.start()
    await second.close()
    message = str(refused.value)
    assert f"pid {os.getpid()}" in message and "babi stop" not in message
    after = os.lstat(server.path)
    assert (after.st_ino, after.st_dev) == (before.st_ino, before.st_dev)
    assert (await exchange(server.path, b'{"type": "echo", "text": "still"}\n', lines=1))[0]["echo"] == "still"


async def test_a_plain_file_as_socket_is_refused_and_kept(tmp_path: Path) -> None:
    plain = tmp_path / "notes.txt"
    plain.write_text("keep me")
    control = ControlServer(plain, HANDLERS)
    with pytest.raises(Exception, match="is not a socket"):
        await control.start()
    await control.close()
    assert plain.read_text() == "keep me"


async def test_a_stale_socket_is_replaced_and_close_removes_only_its_own(tmp_path: Path) -> None:
    path = tmp_path / "c.sock"
    stale = socket.socket(socket.AF_UNIX)
    stale.bind(str(path))
    stale.close()  # a daemon that was killed -9 left this
    control = ControlServer(path, HANDLERS)
    await control.start()
    assert stat.S_IMODE(os.lstat(path).st_mode) == 0o600
    os.unlink(path)  # someone else takes the path while we run
    other = socket.socket(socket.AF_UNIX)
    other.bind(str(path))
    await control.close()
    assert path.is_socket(), "close removed a socket it did not make"
    other.close()


async def test_requests_wait_on_their_own_connection_not_on_others(server: ControlServer) -> None:
    slow = asyncio.create_task(exchange(server.path, b'{"type": "slow", "s": 0.5}\n', lines=1))
    await asyncio.sleep(0.05)
    loop = asyncio.get_running_loop()
    start = loop.time()
    fast = await exchange(server.path, b'{"type": "echo", "text": "quick"}\n', lines=1)
    assert fast[0]["echo"] == "quick" and loop.time() - start < 0.3
    assert (await slow)[0]["ok"]
