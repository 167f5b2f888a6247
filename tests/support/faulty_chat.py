"""An OpenAI-style chat server on 127.0.0.1 that fails in every way a real one can.

Modes: ``ok``, ``hang`` (never answers), ``slow`` (answers after `slow_s`), ``http500``,
``garbage`` (HTML), ``huge`` (a 200 MB answer, streamed), ``trickle`` (a valid answer, a
few bytes at a time, complete only after `slow_s`), ``deep`` (JSON nested 20,000 deep).
``refused`` is no server at all: `refused_url` is a loopback port nobody listens on. It
runs on its own thread and loop, so a daemon in another process or this test's loop can
use it alike.
"""

from __future__ import annotations

import asyncio
import json
import socket
import threading
from typing import Any

from aiohttp import web

HUGE_BYTES = 200 * 1024 * 1024


def refused_url() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"http://127.0.0.1:{port}"


def answer(text: str) -> dict[str, Any]:
    return {"choices": [{"index": 0, "message": {"role": "assistant", "content": text}}]}


class FaultyChatServer:
    def __init__(self, *, slow_s: float = 3.0) -> None:
        self.mode = "ok"
        self.slow_s = slow_s
        self.requests = 0
        self.bytes_sent = 0
        self.loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="faulty-chat", daemon=True)
        self._thread.start()
        if not self._ready.wait(10):
            raise RuntimeError("the chat server did not start")

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        app = web.Application()
        app.router.add_post("/v1/chat/completions", self._handle)
        self._runner = web.AppRunner(app, shutdown_timeout=0.2)
        self.loop.run_until_complete(self._runner.setup())
        site = web.TCPSite(self._runner, "127.0.0.1", 0)
        self.loop.run_until_complete(site.start())
        self.port = self._runner.addresses[0][1]
        self._ready.set()
        self.loop.run_forever()

    async def _handle(self, request: web.Request) -> web.StreamResponse:
        await request.read()
        self.requests += 1
        mode = self.mode
        if mode == "hang":
            await asyncio.sleep(3600)
        if mode == "slow":
            await asyncio.sleep(self.slow_s)
        if mode == "http500":
            return web.json_response({"error": "model crashed"}, status=500)
        if mode == "garbage":
            return web.Response(text="<html>502 bad gateway</html>" * 20, content_type="text/html")
        if mode == "deep":
            return web.Response(body=b"[" * 20_000 + b"]" * 20_000, content_type="application/json")
        if mode in ("huge", "trickle"):
            return await self._stream(request, mode)
        return web.json_response(answer("LLM says hello"))

    async def _stream(self, request: web.Request, mode: str) -> web.StreamResponse:
        response = web.StreamResponse(headers={"Content-Type": "application/json"})
        await response.prepare(request)
        try:
            if mode == "huge":
                head = b'{"choices": [{"message": {"content": "'
                await response.write(head)
                chunk = b"a" * 65536
                while self.bytes_sent < HUGE_BYTES:
                    await response.write(chunk)
                    self.bytes_sent += len(chunk)
                await response.write(b'"}}]}')
            else:
                body = json.dumps(answer("a late but valid answer")).encode()
                step = max(1, len(body) // 20)
                for i in range(0, len(body), step):
                    await response.write(body[i : i + step])
                    self.bytes_sent += step
                    await asyncio.sleep(self.slow_s / 20)
            await response.write_eof()
        except (ConnectionError, RuntimeError):
            pass  # the client stopped reading, as it should
        return response

    def close(self) -> None:
        asyncio.run_coroutine_threadsafe(self._shutdown(), self.loop).result(10)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(10)

    async def _shutdown(self) -> None:
        await self._runner.cleanup()
        rest = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
        for task in rest:
            task.cancel()
        if rest:
            await asyncio.wait(rest, timeout=5)
