"""A client's outbox keeps the newest messages and counts the ones it dropped."""

from __future__ import annotations

import asyncio

import pytest

from babi.web.clients import ClientLimitError, Clients


async def test_a_full_outbox_drops_its_oldest_message() -> None:
    clients = Clients(limit=4, maxsize=3)
    client = clients.add("127.0.0.1:1")
    for i in range(5):
        clients.broadcast(str(i))
    assert client.dropped == 2
    assert [await client.get() for _ in range(3)] == ["2", "3", "4"]


async def test_body_frames_go_only_to_clients_that_asked() -> None:
    clients = Clients(limit=4, maxsize=10)
    face = clients.add("a", wants_body=False)
    control = clients.add("b")
    clients.broadcast("frame", body=True)
    clients.broadcast("event")
    assert await face.get() == "event"
    assert [await control.get(), await control.get()] == ["frame", "event"]
    assert clients.wants_body


async def test_the_limit_and_a_closed_client() -> None:
    clients = Clients(limit=1, maxsize=2)
    client = clients.add("a")
    with pytest.raises(ClientLimitError, match="web.max_clients = 1"):
        clients.add("b")
    waiting = asyncio.create_task(client.get())
    await asyncio.sleep(0)
    clients.remove(client)
    with pytest.raises(ConnectionResetError):
        await asyncio.wait_for(waiting, 1)
    clients.add("b")  # room again
