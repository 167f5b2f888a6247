"""The daemon's web server: the face page, the control page and the event stream.

It runs on the daemon's own event loop (aiohttp) and owns no robot logic: requests go
through `babi.control.dispatch` to the same handlers as the control socket, and the pages
learn everything from the bus. A server that cannot bind (port taken, address not on
this host) is logged and left off; the robot runs on without its pages.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import json
import logging
import time
from collections.abc import Callable, Coroutine, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Protocol

from aiohttp import WSMsgType, web

from babi.config import WebConfig
from babi.control import MAX_REQUEST, ControlError, Handler, decode_request, dispatch
from babi.design.face import TALK_PERIOD_MS
from babi.errors import BabiError
from babi.events import Event, EventBus, FaceChanged
from babi.paths import resolve_state_dir
from babi.tasks import Spawn, spawn_task
from babi.web.access import TOKEN_FILE, Access, is_loopback, load_or_create_token
from babi.web.body_view import BodyView
from babi.web.clients import Client, ClientLimitError, Clients
from babi.web.conversation import Conversation
from babi.web.messages import dumps, event_message, jsonable

log = logging.getLogger(__name__)

WEB_REQUESTS = ("say", "stop", "status", "motion")
"""Control requests the web may make; ``listen`` (a file path on the host) is socket-only."""
MAX_INFLIGHT = 8
"""Requests one event-stream client may have waiting for answers at once."""

STATIC: Mapping[str, tuple[str, str]] = {
    "index.html": ("babi.web.static", "text/html"),
    "face.html": ("babi.web.static", "text/html"),
    "style.css": ("babi.web.static", "text/css"),
    "stream.js": ("babi.web.static", "text/javascript"),
    "face_page.js": ("babi.web.static", "text/javascript"),
    "control.js": ("babi.web.static", "text/javascript"),
    "body_view.js": ("babi.web.static", "text/javascript"),
    "icon.svg": ("babi.web.static", "image/svg+xml"),
    "manifest.webmanifest": ("babi.web.static", "application/manifest+json"),
    "face.js": ("babi.design", "text/javascript"),
}
"""Everything the pages load; nothing comes from anywhere else."""


class FaceSource(Protocol):
    """What the pages need of the face stage."""

    emotion: str
    speaking: bool

    @property
    def designs(self) -> Mapping[str, Any]:
        """Design name -> design (with ``genes.values``, p1..p10)."""
        ...


@dataclass(frozen=True, slots=True)
class CommandButton:
    name: str
    phrase: str
    """What the button says to BaBi, in the daemon's language."""
    motion: str | None


class WebServer:
    def __init__(
        self,
        config: WebConfig,
        bus: EventBus,
        handlers: Mapping[str, Handler],
        *,
        body: BodyView | None = None,
        face: FaceSource | None = None,
        commands: Sequence[CommandButton] = (),
        motions: Sequence[str] = (),
        token_path: Path | None = None,
        version: str = "",
        studio: web.Application | None = None,
        spawn: Spawn = spawn_task,
    ) -> None:
        self.config = config
        self.bus = bus
        self.handlers = {k: v for k, v in handlers.items() if k in WEB_REQUESTS}
        self.body = body
        self.face = face
        self.commands = list(commands)
        self.motions = list(motions)
        self.token_path = token_path
        self.version = version
        self.studio = studio
        self._spawn_task = spawn
        self.clients = Clients(limit=config.max_clients, maxsize=config.client_queue)
        self.conversation = Conversation()
        self.url: str | None = None
        self.error: str | None = None
        self._runner: web.AppRunner | None = None
        self._tasks: set[asyncio.Task[Any]] = set()
        self._unsubscribe: Callable[[], None] = lambda: None
        self._static: dict[str, tuple[bytes, str]] = {}

    # --- lifecycle --------------------------------------------------------------------

    async def start(self) -> None:
        """Bind and serve; a bind that fails leaves the server off with `error` set."""
        token = None
        if not is_loopback(self.config.host):
            token = load_or_create_token(self.token_path or resolve_state_dir() / TOKEN_FILE)
        access = Access(self.config, token)
        self._static = {name: (_read_static(pkg, name), ctype) for name, (pkg, ctype) in STATIC.items()}
        app = web.Application(middlewares=[access.middleware], client_max_size=MAX_REQUEST)
        self._routes(app)
        runner = web.AppRunner(app, access_log=None, shutdown_timeout=2.0)
        await runner.setup()
        site = web.TCPSite(runner, self.config.host, self.config.port, backlog=64)
        try:
            await site.start()
        except OSError as exc:
            await runner.cleanup()
            self.error = _bind_error(self.config, exc)
            log.error("web: %s; the daemon runs on without the web pages", self.error)
            return
        self._runner = runner
        port = _bound_port(runner) or self.config.port
        host = self.config.host if ":" not in self.config.host else f"[{self.config.host}]"
        self.url = f"http://{host}:{port}/"
        self._unsubscribe = self.bus.add_listener(self._on_event)
        if self.body is not None:
            self._spawn(self._body_feed(), "web-body")
        log.info(
            "web: serving %s (face page %sface)%s", self.url, self.url, "" if token is None else ", token required"
        )

    async def close(self) -> None:
        self._unsubscribe()
        self._unsubscribe = lambda: None
        self.clients.close_all()
        for task in list(self._tasks):
            task.cancel()
        if self._tasks:
            await asyncio.wait(self._tasks)
        if self._runner is not None:
            runner, self._runner = self._runner, None
            await runner.cleanup()
        if self.body is not None:
            self.body.close()

    def status(self) -> dict[str, Any]:
        if self._runner is None:
            return {"state": "off", "error": self.error or "not started", "url": None}
        return {
            "state": "serving",
            "url": self.url,
            "token_required": not is_loopback(self.config.host),
            "clients": self.clients.status(),
            "body_view": self.body.source if self.body else None,
        }

    def _spawn(self, coro: Coroutine[Any, Any, Any], name: str) -> asyncio.Task[Any]:
        task = self._spawn_task(coro, name)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        return task

    # --- routes -----------------------------------------------------------------------

    def _routes(self, app: web.Application) -> None:
        app.router.add_get("/", self._page("index.html"))
        app.router.add_get("/face", self._page("face.html"))
        app.router.add_get("/static/{name}", self._static_file)
        app.router.add_get("/favicon.ico", self._favicon)
        app.router.add_get("/events", self._events)
        app.router.add_get("/api/status", self._api_status)
        app.router.add_post("/api/{request}", self._api_request)
        if self.studio is not None:
            app.add_subapp("/design/", self.studio)
        else:
            app.router.add_get("/design/", self._no_studio)

    def _page(self, name: str) -> Any:
        async def page(request: web.Request) -> web.Response:
            body, ctype = self._static[name]
            return web.Response(body=body, content_type=ctype, charset="utf-8")

        return page

    async def _static_file(self, request: web.Request) -> web.Response:
        found = self._static.get(request.match_info["name"])
        if found is None:
            raise web.HTTPNotFound(text=f"no such file: {request.match_info['name']}")
        body, ctype = found
        return web.Response(body=body, content_type=ctype, charset="utf-8" if ctype.startswith("text/") else None)

    async def _favicon(self, request: web.Request) -> web.Response:
        body, ctype = self._static["icon.svg"]
        return web.Response(body=body, content_type=ctype)

    async def _no_studio(self, request: web.Request) -> web.Response:
        return web.json_response(
            {"ok": False, "error": "the design studio is not part of this babi (babi.design.studio, issue 13)"},
            status=404,
        )

    async def _api_status(self, request: web.Request) -> web.Response:
        return _reply_response(await dispatch(self.handlers, {"type": "status"}))

    async def _api_request(self, request: web.Request) -> web.Response:
        kind = request.match_info["request"]
        if kind not in self.handlers or kind == "status":
            known = ", ".join(f"POST /api/{k}" for k in self.handlers if k != "status")
            return web.json_response({"ok": False, "error": f"no such request {kind!r} (known: {known})"}, status=404)
        payload: Any = {}
        if request.can_read_body:
            if request.content_type != "application/json":
                return web.json_response(
                    {"ok": False, "error": f"send JSON (Content-Type: application/json), not {request.content_type}"},
                    status=415,
                )
            try:
                payload = decode_request(await request.read())
            except ControlError as exc:  # deep nesting, huge numbers and NaN too: the socket's rules
                return web.json_response({"ok": False, "error": str(exc)}, status=400)
        return _reply_response(await dispatch(self.handlers, {**payload, "type": kind, "source": "web"}))

    # --- the event stream -------------------------------------------------------------

    async def _events(self, request: web.Request) -> web.StreamResponse:
        ws = web.WebSocketResponse(heartbeat=20.0, max_msg_size=MAX_REQUEST)
        if not ws.can_prepare(request).ok:
            return web.json_response({"ok": False, "error": "/events is a websocket (ws://.../events)"}, status=400)
        hello = await self._hello(request)
        try:
            client = self.clients.add(_peer(request), wants_body=request.query.get("body", "1") != "0")
        except ClientLimitError as exc:
            return web.json_response({"ok": False, "error": str(exc)}, status=503)
        client.put(dumps(hello))
        inflight: set[asyncio.Task[None]] = set()
        sender: asyncio.Task[None] | None = None
        try:
            await ws.prepare(request)
            sender = asyncio.create_task(self._send(ws, client), name=f"babi-web-send-{client.id}")
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    self._on_client_text(client, message.data, inflight)
                elif message.type == WSMsgType.BINARY:
                    client.put(_error_message("binary frames are not understood; send JSON text"))
                elif message.type == WSMsgType.ERROR:
                    log.info("web: client %s: %s", client.id, ws.exception())
        finally:
            self.clients.remove(client)
            ended = set(inflight) | ({sender} if sender else set())
            for task in ended:
                task.cancel()
            if ended:
                await asyncio.wait(ended)
            for task in ended:
                if not task.cancelled() and task.exception() is not None:
                    log.error("web: client %s: %s failed", client.id, task.get_name(), exc_info=task.exception())
            await ws.close()
        return ws

    async def _hello(self, request: web.Request) -> dict[str, Any]:
        status = await dispatch(self.handlers, {"type": "status"})
        hello: dict[str, Any] = {
            "type": "hello",
            "wall": time.time(),
            "version": self.version,
            "status": status,
            "commands": [{"name": c.name, "phrase": c.phrase, "motion": c.motion} for c in self.commands],
            "motions": self.motions,
            "conversation": self.conversation.as_list(),
            "face": self._face_state(),
        }
        if self.body is not None:
            hello["body"] = {
                "source": self.body.source,
                "params": self.body.params(),
                "state": jsonable(self.body.state()),
                "trail": [[round(v, 4) for v in p] for p in self.body.trail()],
            }
        return hello

    def _face_state(self) -> dict[str, Any] | None:
        face = self.face
        if face is None:
            return None
        return {
            "emotion": face.emotion,
            "speaking": face.speaking,
            "genes": self._genes(face.emotion),
            "designs": {name: list(d.genes.values) for name, d in face.designs.items()},
            "talk_period_ms": TALK_PERIOD_MS,
        }

    def _genes(self, emotion: str) -> list[int] | None:
        design = self.face.designs.get(emotion) if self.face else None
        return list(design.genes.values) if design is not None else None

    def _on_client_text(self, client: Client, data: str, inflight: set[asyncio.Task[None]]) -> None:
        try:
            request = decode_request(data)
        except ControlError as exc:
            client.put(_error_message(str(exc)))
            return
        if request.get("type") not in self.handlers:
            client.put(
                _error_message(
                    f"unknown request type {request.get('type')!r} (known: {', '.join(self.handlers)})", request
                )
            )
            return
        if len(inflight) >= MAX_INFLIGHT:
            client.put(_error_message(f"busy: {MAX_INFLIGHT} requests of this client are still waiting", request))
            return
        task = asyncio.create_task(self._answer(client, request), name=f"babi-web-request-{client.id}")
        inflight.add(task)
        task.add_done_callback(inflight.discard)

    async def _answer(self, client: Client, request: dict[str, Any]) -> None:
        reply = await dispatch(self.handlers, {**request, "source": "web"})
        client.put(dumps({"type": "response", "id": jsonable(request.get("id")), "request": request["type"], **reply}))

    async def _send(self, ws: web.WebSocketResponse, client: Client) -> None:
        try:
            while True:
                message = await client.get()
                try:
                    await asyncio.wait_for(ws.send_str(message), self.config.send_timeout_s)
                except TimeoutError:
                    log.warning(
                        "web: client %s (%s) took no message for %g s; disconnecting it",
                        client.id,
                        client.peer,
                        self.config.send_timeout_s,
                    )
                    break
                client.sent += 1
        except (ConnectionError, RuntimeError) as exc:  # closed under us
            log.debug("web: client %s gone: %s", client.id, exc)
        finally:
            self.clients.remove(client)
            with contextlib.suppress(Exception):
                await ws.close()

    def _on_event(self, event: Event) -> None:
        wall = time.time()
        if len(self.clients):
            extra: dict[str, Any] = {}
            if isinstance(event, FaceChanged):
                extra["genes"] = self._genes(event.emotion)
            self.clients.broadcast(dumps(event_message(event, wall=wall, **extra)))
        entry = self.conversation.update(event, wall)
        if entry is not None and len(self.clients):
            self.clients.broadcast(dumps({"type": "utterance", "wall": wall, **entry.as_dict()}))

    async def _body_feed(self) -> None:
        """Body frames at `body_hz` while anything about the body changes, none while it rests."""
        assert self.body is not None
        loop = asyncio.get_running_loop()
        period = 1.0 / self.config.body_hz
        deadline = loop.time()
        last: dict[str, Any] | None = None
        while True:
            deadline = max(deadline + period, loop.time())
            await asyncio.sleep(deadline - loop.time())
            if not self.clients.wants_body:
                last = None
                continue
            state = jsonable(self.body.state())
            same = {k: v for k, v in state.items() if k != "t"}
            if same == last:
                continue
            last = same
            self.clients.broadcast(
                dumps({"type": "body", "wall": time.time(), "source": self.body.source, **state}), body=True
            )


def _peer(request: web.Request) -> str:
    peer = request.transport.get_extra_info("peername") if request.transport else None
    if isinstance(peer, tuple) and len(peer) >= 2:
        return f"{peer[0]}:{peer[1]}"
    return request.remote or "?"


def _reply_response(reply: dict[str, Any]) -> web.Response:
    """What `babi say --json` prints, with a status code that says how it went."""
    status = 200
    if not reply.get("ok"):
        error = str(reply.get("error", ""))
        status = 503 if error.startswith("busy") else 504 if error.startswith("no answer within") else 400
    return web.json_response(reply, status=status, dumps=lambda o: json.dumps(o, ensure_ascii=False))


def _error_message(message: str, request: Mapping[str, Any] | None = None) -> str:
    error: dict[str, Any] = {"type": "error", "ok": False, "error": message}
    if request is not None and "id" in request:
        error["id"] = jsonable(request["id"])
    return dumps(error)


def _read_static(package: str, name: str) -> bytes:
    try:
        return resources.files(package).joinpath(name).read_bytes()
    except OSError as exc:  # a broken install
        raise BabiError(f"web: {package}/{name} is missing from this babi install: {exc}") from None


def _bound_port(runner: web.AppRunner) -> int | None:
    for address in runner.addresses:
        if isinstance(address, tuple) and len(address) >= 2:
            return int(address[1])
    return None


def _bind_error(config: WebConfig, exc: OSError) -> str:
    where = f"{config.host}:{config.port}"
    if exc.errno == errno.EADDRINUSE:
        return f"cannot listen on {where}: the port is in use (another babi or another program); set web.port"
    if exc.errno in (errno.EADDRNOTAVAIL, errno.EAFNOSUPPORT, None):
        return f"cannot listen on {where}: {exc.strerror or exc} (web.host is not an address of this machine)"
    if exc.errno == errno.EACCES:
        return f"cannot listen on {where}: permission denied (ports below 1024 need privileges; set web.port)"
    return f"cannot listen on {where}: {exc.strerror or exc}"
