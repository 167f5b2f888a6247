"""`babi design studio`: the studio pages on loopback when no daemon runs, with an emulated body.

The same sub-application the daemon's web server mounts, at the same path (``/design/``),
so a bookmark works with either. Only loopback addresses are served: the standalone studio
has no token, and remote access is what the daemon's web server (with its token) is for.
Requests whose Origin is another site are refused, so a page elsewhere cannot drive it.
"""

from __future__ import annotations

import asyncio
import ipaddress
import signal
from collections.abc import Awaitable, Callable
from pathlib import Path
from urllib.parse import urlsplit

from aiohttp import web

from babi.design.store import DesignStore
from babi.design.studio.app import create_studio_app
from babi.design.studio.body import EmulatorBody
from babi.errors import ConfigError

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def check_loopback(host: str) -> None:
    name = host.strip("[]")
    try:
        loopback = name == "localhost" or ipaddress.ip_address(name).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise ConfigError(
            f"--host {host}: the standalone studio serves loopback only (127.0.0.1, ::1, localhost); "
            "for other machines use the daemon's web server, which requires its token"
        )


@web.middleware
async def same_origin(request: web.Request, handler: Handler) -> web.StreamResponse:
    origin = request.headers.get("Origin")
    if origin is not None and origin != "null" and urlsplit(origin).netloc != request.host:
        return web.json_response({"ok": False, "error": f"origin {origin} is not this studio"}, status=403)
    return await handler(request)


def standalone_app(store: DesignStore, body: EmulatorBody, *, work_dir: Path | None = None) -> web.Application:
    root = web.Application(middlewares=[same_origin])

    async def to_studio(request: web.Request) -> web.StreamResponse:
        raise web.HTTPFound("/design/")

    root.router.add_get("/", to_studio)
    root.router.add_get("/design", to_studio)
    root.add_subapp("/design/", create_studio_app(store=store, body=body, work_dir=work_dir))
    return root


async def serve(
    *,
    host: str = "127.0.0.1",
    port: int = 8766,
    store: DesignStore,
    work_dir: Path | None = None,
    ready: Callable[[str], None] = print,
    stop: asyncio.Event | None = None,
) -> None:
    check_loopback(host)
    stop = stop or asyncio.Event()
    loop = asyncio.get_running_loop()
    signals = (signal.SIGINT, signal.SIGTERM)
    for sig in signals:
        loop.add_signal_handler(sig, stop.set)
    try:
        async with EmulatorBody() as body:
            runner = web.AppRunner(standalone_app(store, body, work_dir=work_dir), shutdown_timeout=1.0)
            await runner.setup()
            try:
                site = web.TCPSite(runner, host, port)
                try:
                    await site.start()
                except OSError as exc:
                    raise ConfigError(f"cannot serve the studio on {host}:{port}: {exc.strerror or exc}") from None
                bound = runner.addresses[0][1] if runner.addresses else port
                ready(f"http://{'[' + host + ']' if ':' in host else host}:{bound}/design/")
                await stop.wait()
            finally:
                await runner.cleanup()
    finally:
        for sig in signals:
            loop.remove_signal_handler(sig)
