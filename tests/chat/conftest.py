"""Real HTTP chat servers on 127.0.0.1 (aiohttp), speaking the OpenAI and Ollama APIs."""

from __future__ import annotations

import asyncio
import socket
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import pytest
from aiohttp import web


@dataclass
class ChatServer:
    """A loopback server; `requests` records (path, headers, json body) of each request."""

    base_url: str = ""
    mode: str = "ok"
    """ok | slow | text | shape | http500 | empty"""
    requests: list[tuple[str, dict[str, str], Any]] = field(default_factory=list)
    release: asyncio.Event = field(default_factory=asyncio.Event)


def _answer(server: ChatServer, flavour: str, body: Any) -> web.StreamResponse:
    last = body["messages"][-1]["content"]
    text = f"{flavour} says: you said {last!r}"
    if server.mode == "text":
        return web.Response(text="<html>proxy error</html>", content_type="text/html")
    if server.mode == "shape":
        return web.json_response({"choices": [], "message": None, "error": "nope"})
    if server.mode == "empty":
        data: Any = {"choices": [{"message": {"content": "  "}}], "message": {"content": ""}}
        return web.json_response(data)
    if server.mode == "http500":
        return web.json_response({"error": "model crashed"}, status=500)
    if flavour == "openai":
        return web.json_response(
            {
                "id": "chatcmpl-1",
                "object": "chat.completion",
                "model": body.get("model"),
                "choices": [{"index": 0, "finish_reason": "stop", "message": {"role": "assistant", "content": text}}],
            }
        )
    return web.json_response(
        {
            "model": body.get("model"),
            "done": True,
            "message": {"role": "assistant", "content": text},
        }
    )


@pytest.fixture
async def chat_server() -> AsyncIterator[Callable[[], Awaitable[ChatServer]]]:
    runners: list[web.AppRunner] = []
    servers: list[ChatServer] = []

    async def start() -> ChatServer:
        server = ChatServer()

        async def handle(request: web.Request) -> web.StreamResponse:
            body = await request.json()
            server.requests.append((request.path, dict(request.headers), body))
            if server.mode == "slow":
                await server.release.wait()
            flavour = "openai" if request.path == "/v1/chat/completions" else "ollama"
            return _answer(server, flavour, body)

        app = web.Application()
        app.router.add_post("/v1/chat/completions", handle)
        app.router.add_post("/api/chat", handle)
        runner = web.AppRunner(app, shutdown_timeout=1.0)
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", 0)
        await site.start()
        host, port = runner.addresses[0][:2]
        server.base_url = f"http://{host}:{port}"
        runners.append(runner)
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.release.set()
    for runner in runners:
        await runner.cleanup()


@pytest.fixture
def dead_url() -> str:
    """A loopback port nobody listens on (bound, then closed)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}"
