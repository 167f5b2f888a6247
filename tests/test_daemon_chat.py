"""Chat through the running daemon against real HTTP servers on 127.0.0.1."""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from aiohttp import web

from tests.conftest import start_daemon


class ChatServer:
    """OpenAI- and Ollama-style endpoints whose behaviour a test switches."""

    def __init__(self) -> None:
        self.mode = "ok"
        self.requests: list[dict] = []
        self.loop = asyncio.new_event_loop()
        self.port = 0
        self._ready = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        self._ready.wait(10)

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        app = web.Application()
        app.router.add_post("/v1/chat/completions", self._openai)
        app.router.add_post("/api/chat", self._ollama)
        runner = self.runner = web.AppRunner(app, shutdown_timeout=0.1)
        self.loop.run_until_complete(runner.setup())
        site = web.TCPSite(runner, "127.0.0.1", 0)
        self.loop.run_until_complete(site.start())
        self.port = site._server.sockets[0].getsockname()[1]  # type: ignore[union-attr]
        self._ready.set()
        self.loop.run_forever()

    async def _misbehave(self) -> web.Response | None:
        if self.mode == "slow":
            await asyncio.sleep(5)
        if self.mode == "garbage":
            return web.Response(text="<html>not json</html>", content_type="text/html")
        if self.mode == "error":
            return web.Response(status=500, text="boom")
        return None

    async def _openai(self, request: web.Request) -> web.Response:
        body = await request.json()
        self.requests.append({"path": "openai", "body": body, "auth": request.headers.get("Authorization")})
        bad = await self._misbehave()
        if bad is not None:
            return bad
        question = body["messages"][-1]["content"]
        return web.json_response({"choices": [{"message": {"role": "assistant", "content": f"LLM says: {question}"}}]})

    async def _ollama(self, request: web.Request) -> web.Response:
        body = await request.json()
        self.requests.append({"path": "ollama", "body": body})
        bad = await self._misbehave()
        if bad is not None:
            return bad
        return web.json_response({"message": {"role": "assistant", "content": "Ollama says hi"}, "done": True})

    def close(self) -> None:
        asyncio.run_coroutine_threadsafe(self.runner.cleanup(), self.loop).result(10)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)


@pytest.fixture
def chat_server() -> Iterator[ChatServer]:
    server = ChatServer()
    yield server
    server.close()


def ask(daemon, text: str) -> tuple[dict, float]:
    t0 = time.monotonic()
    result = daemon.say(text, "--json")
    return json.loads(result.stdout), time.monotonic() - t0


def test_openai_backend_with_key_from_env_and_history(tmp_path: Path, chat_server: ChatServer) -> None:
    config = (
        f'[chat]\nbackend = "openai"\nbase_url = "http://127.0.0.1:{chat_server.port}"\n'
        f'model = "tiny"\napi_key_env = "BABI_TEST_KEY"\ntimeout_s = 2.0\n'
    )
    daemon = start_daemon(tmp_path, config=config, env={"BABI_TEST_KEY": "sk-secret-123"})
    try:
        first, _ = ask(daemon, "What is Newton's first law?")
        assert first["reply"] == "LLM says: What is Newton's first law?" and first["intent"] == "chat"
        ask(daemon, "And the second?")
        last = chat_server.requests[-1]
        assert last["auth"] == "Bearer sk-secret-123"
        messages = last["body"]["messages"]
        assert messages[0]["role"] == "system" and "BaBi" in messages[0]["content"]
        assert [m["content"] for m in messages[1:]] == [
            "What is Newton's first law?",
            "LLM says: What is Newton's first law?",
            "And the second?",
        ]
        assert last["body"]["model"] == "tiny"
        # Commands never reach the chat server.
        before = len(chat_server.requests)
        assert ask(daemon, "open")[0]["reply"] == "Hello, I am BaBi."
        assert len(chat_server.requests) == before
        assert "sk-secret-123" not in daemon.log()
    finally:
        daemon.stop()


def test_ollama_backend(tmp_path: Path, chat_server: ChatServer) -> None:
    config = f'[chat]\nbackend = "ollama"\nbase_url = "http://127.0.0.1:{chat_server.port}"\nmodel = "llama3.2:1b"\n'
    daemon = start_daemon(tmp_path, config=config)
    try:
        reply, _ = ask(daemon, "How do I cook braised pork?")
        assert reply["reply"] == "Ollama says hi"
        assert chat_server.requests[-1]["body"]["stream"] is False
    finally:
        daemon.stop()


@pytest.mark.parametrize("mode", ["slow", "garbage", "error", "dead"])
def test_failing_backend_falls_back_to_the_builtin_answer_in_time(
    tmp_path: Path, chat_server: ChatServer, mode: str
) -> None:
    port = chat_server.port
    if mode == "dead":
        with socket.socket() as s:  # a port nobody listens on
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
    chat_server.mode = mode
    timeout = 1.0
    config = (
        f'[chat]\nbackend = "openai"\nbase_url = "http://127.0.0.1:{port}"\nmodel = "m"\n'
        f"timeout_s = {timeout}\nretry_s = 0.0\n"
    )
    daemon = start_daemon(tmp_path, config=config)
    try:
        for _ in range(3):
            # Not a skill's question (those never reach the backend): the fallback answers it.
            reply, took = ask(daemon, "What is Newton's first law?")
            assert reply["ok"] and reply["reply"].startswith("Newton's first law says")
            # Measured by the daemon, from the request to the answer (the CLI's own start-up
            # is not the daemon's latency).
            assert reply["timings_ms"]["reply"] < (timeout + 0.5) * 1000
            assert took < timeout + 0.5 + 2.0
        log = daemon.log()
        # With retry_s = 0 every request tries the server again, yet the failure is logged once.
        assert log.count("chat backend openai failed") == 1, log
        assert daemon.proc.poll() is None
    finally:
        daemon.stop()
