"""The studio as an aiohttp sub-application: the Fig. 48 page, its JSON API and an event stream.

Mounted at ``/design/`` - by the daemon's web server (which adds its token and Origin checks)
or by `babi design studio` when no daemon runs - it serves, relative to its mount point:

- ``GET  ./``                              the page (static HTML, JS, CSS from the package; no CDN)
- ``GET  ./api/session/NAME``              the state of design session NAME (an emotion)
- ``POST ./api/session/NAME/OP``           one operation of the person (JSON body), answered
                                           with the new state; a bad request is 400 with
                                           ``{"ok": false, "error": ...}`` and changes nothing
- ``GET  ./api/session/NAME/events``       a websocket that sends the state whenever it changes
- ``GET  ./api/preview?genes=G``           a design's motion as joint poses, for the 3D figure
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from babi.control import ControlError, decode_request
from babi.design.autosearch import SearchConfig
from babi.design.genes import Genes
from babi.design.store import Design, DesignStore
from babi.design.studio.state import Studio, StudioBody
from babi.errors import BabiError, DesignError

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "static"
FACE_JS = STATIC.parent.parent / "face.js"
STUDIO = web.AppKey("studio", Studio)
SOCKETS = web.AppKey("sockets", set[web.WebSocketResponse])
MAX_BODY = 64 * 1024
MAX_SOCKETS = 32
EVENT_MIN_INTERVAL_S = 0.03


def create_studio_app(
    *,
    store: DesignStore | None = None,
    body: StudioBody | None = None,
    work_dir: str | Path | None = None,
    search: SearchConfig | None = None,
    seed: int | None = None,
    on_saved: Callable[[Design], None] | None = None,
) -> web.Application:
    """The studio sub-application; mount it with ``app.add_subapp("/design/", studio)``.

    `body` plays candidates' motions (the daemon's body, or `EmulatorBody`); `on_saved` hears
    of every design saved, so a running face stage can pick it up at once.
    """
    studio = Studio(store or DesignStore(), body=body, work_dir=work_dir, search=search, seed=seed, on_saved=on_saved)
    app = web.Application()
    app[STUDIO] = studio
    app.router.add_get("/", _index)
    app.router.add_get("/static/face.js", _face_model)  # the one face.py port (babi/design/face.js)
    app.router.add_static("/static/", STATIC, follow_symlinks=False)
    app.router.add_get("/api/session/{name}", _get_state)
    app.router.add_post("/api/session/{name}/{op}", _post_operation)
    app.router.add_get("/api/session/{name}/events", _events)
    app.router.add_get("/api/preview", _preview)
    app.cleanup_ctx.append(_lifecycle)
    return app


async def _lifecycle(app: web.Application) -> AsyncIterator[None]:
    studio = app[STUDIO]
    await studio.start()
    sockets: set[web.WebSocketResponse] = set()
    app[SOCKETS] = sockets
    try:
        yield
    finally:
        for ws in list(sockets):
            await ws.close()
        await studio.aclose()


def _error(status: int, message: str) -> web.Response:
    return web.json_response({"ok": False, "error": message}, status=status)


async def _index(request: web.Request) -> web.StreamResponse:
    return web.FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})


async def _face_model(request: web.Request) -> web.StreamResponse:
    return web.FileResponse(FACE_JS, headers={"Content-Type": "text/javascript"})


async def _get_state(request: web.Request) -> web.Response:
    studio = request.app[STUDIO]
    try:
        search = await studio.session(request.match_info["name"])
        return web.json_response({"ok": True, **studio.snapshot(search.session.name)})
    except DesignError as exc:
        return _error(400, str(exc))


async def _post_operation(request: web.Request) -> web.Response:
    studio = request.app[STUDIO]
    # the mounting application's limit applies to the request, so check ours here
    raw = await request.content.read(MAX_BODY + 1)
    if len(raw) > MAX_BODY:
        return _error(413, f"request body larger than {MAX_BODY} bytes")
    try:
        args: Any = decode_request(raw) if raw.strip() else {}
    except ControlError as exc:
        return _error(400, f"request body: {exc}")
    try:
        state = await studio.operate(request.match_info["name"], request.match_info["op"], args)
    except DesignError as exc:
        return _error(400, str(exc))
    except BabiError as exc:
        return _error(409, str(exc))
    return web.json_response({"ok": True, **state})


async def _preview(request: web.Request) -> web.Response:
    text = request.query.get("genes", "")
    try:
        genes = Genes.parse(text)
    except DesignError as exc:
        return _error(400, f"query 'genes': {exc}")
    return web.json_response({"ok": True, **Studio.preview(genes)})


async def _events(request: web.Request) -> web.StreamResponse:
    studio = request.app[STUDIO]
    sockets = request.app[SOCKETS]
    if len(sockets) >= MAX_SOCKETS:
        return _error(503, f"too many event streams (at most {MAX_SOCKETS})")
    try:
        search = await studio.session(request.match_info["name"])
    except DesignError as exc:
        return _error(400, str(exc))
    name = search.session.name
    ws = web.WebSocketResponse(heartbeat=20.0, max_msg_size=4096)
    await ws.prepare(request)
    sockets.add(ws)

    async def push() -> None:
        revision = -1
        while not ws.closed:
            revision = studio.revision
            await ws.send_json({"type": "state", **studio.snapshot(name)})
            await studio.wait_changed(revision)
            await asyncio.sleep(EVENT_MIN_INTERVAL_S)  # a burst of changes is one message

    pusher = asyncio.create_task(push(), name="babi-studio-events")
    try:
        async for message in ws:
            if message.type is WSMsgType.TEXT:
                await ws.send_json({"type": "error", "error": "this stream only sends; POST operations instead"})
            elif message.type is WSMsgType.ERROR:
                break
    finally:
        sockets.discard(ws)
        pusher.cancel()
        await asyncio.wait({pusher})
        if not pusher.cancelled() and pusher.exception() is not None:
            log.debug("studio event stream ended: %r", pusher.exception())
    return ws
