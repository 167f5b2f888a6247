"""Event-stream clients: a bounded outbox each, so one slow browser never holds up the
loop or the others.

Publishing puts the (already encoded) message in every outbox and returns; a full outbox
drops its oldest message and counts it, as `EventBus.subscribe` does. Each client has its
own sender task; one that cannot take a message within the send timeout is disconnected.
"""

from __future__ import annotations

import asyncio
import itertools
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field


@dataclass(eq=False)
class Client:
    id: int
    peer: str
    wants_body: bool
    maxsize: int
    dropped: int = 0
    sent: int = 0
    _outbox: deque[str] = field(default_factory=deque)
    _ready: asyncio.Event = field(default_factory=asyncio.Event)
    closed: bool = False

    def put(self, message: str) -> None:
        if self.closed:
            return
        if len(self._outbox) >= self.maxsize:
            self._outbox.popleft()
            self.dropped += 1
        self._outbox.append(message)
        self._ready.set()

    async def get(self) -> str:
        while not self._outbox:
            if self.closed:
                raise ConnectionResetError("client closed")
            self._ready.clear()
            await self._ready.wait()
        return self._outbox.popleft()

    def close(self) -> None:
        self.closed = True
        self._ready.set()

    def status(self) -> dict[str, object]:
        return {"id": self.id, "peer": self.peer, "sent": self.sent, "dropped": self.dropped}


class ClientLimitError(Exception):
    pass


class Clients:
    """The connected clients, at most `limit` at once."""

    def __init__(self, *, limit: int, maxsize: int) -> None:
        self.limit = limit
        self.maxsize = maxsize
        self._clients: dict[int, Client] = {}
        self._ids = itertools.count(1)

    def add(self, peer: str, *, wants_body: bool = True) -> Client:
        if len(self._clients) >= self.limit:
            raise ClientLimitError(f"too many event-stream clients (web.max_clients = {self.limit})")
        client = Client(id=next(self._ids), peer=peer, wants_body=wants_body, maxsize=self.maxsize)
        self._clients[client.id] = client
        return client

    def remove(self, client: Client) -> None:
        client.close()
        self._clients.pop(client.id, None)

    def broadcast(self, message: str, *, body: bool = False) -> None:
        for client in self._clients.values():
            if not body or client.wants_body:
                client.put(message)

    @property
    def wants_body(self) -> bool:
        return any(c.wants_body for c in self._clients.values())

    def __len__(self) -> int:
        return len(self._clients)

    def __iter__(self) -> Iterator[Client]:
        return iter(list(self._clients.values()))

    def close_all(self) -> None:
        for client in list(self._clients.values()):
            self.remove(client)

    def status(self) -> list[dict[str, object]]:
        return [c.status() for c in self._clients.values()]
