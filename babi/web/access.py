"""Who may use the web server: loopback by default, a token for any other bind, and
same-origin pages only for the event stream and for anything that changes state.

Loopback binds are guarded against DNS rebinding (the Host header must name this
machine), because a page on any web site can make the browser talk to 127.0.0.1. Any
other bind needs the token, taken from ``?token=`` (then kept in an HttpOnly cookie so the
page's scripts and websocket carry it), an ``Authorization: Bearer`` header or the cookie.
"""

from __future__ import annotations

import hmac
import ipaddress
import logging
import os
import secrets
from collections.abc import Awaitable, Callable
from pathlib import Path
from urllib.parse import urlsplit

from aiohttp import hdrs, web

from babi.config import Config, WebConfig, state_dir
from babi.errors import ConfigError

log = logging.getLogger(__name__)

COOKIE = "babi_token"
TOKEN_FILE = "web-token"
Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def is_loopback(host: str) -> bool:
    """True for names and addresses only this machine can reach."""
    name = host.strip().strip("[]").lower()
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def token_path(config: Config) -> Path:
    """``web.token_file``, else ``web-token`` in babi's state dir (`babi.config.state_dir`)."""
    if config.web.token_file:
        return config.resolve(config.web.token_file)
    return state_dir(config) / TOKEN_FILE


def load_or_create_token(path: Path) -> str:
    """The token in `path`, made (32 random bytes, mode 0600) if the file does not exist.

    A file that others can read is refused rather than trusted: anyone who read it could
    drive the robot."""
    try:
        return _read_token(path)
    except FileNotFoundError:
        pass
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # another process made it first: use theirs
        return _read_token(path)
    except OSError as exc:
        raise ConfigError(f"web.token_file: cannot create {path}: {exc.strerror or exc}") from None
    with os.fdopen(fd, "w") as file:
        file.write(token + "\n")
    log.info("web: made a new access token in %s", path)
    return token


def _read_token(path: Path) -> str:
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"web.token_file: cannot read {path}: {getattr(exc, 'strerror', None) or exc}") from None
    if mode & 0o077:
        raise ConfigError(
            f"web.token_file: {path} can be read by other users (mode {mode & 0o777:o}); "
            f"run `chmod 600 {path}` or delete it to get a new token"
        )
    if len(text) < 16:
        raise ConfigError(f"web.token_file: {path} holds no usable token (delete it to get a new one)")
    return text


class Access:
    """The checks every request passes, as one aiohttp middleware."""

    def __init__(self, config: WebConfig, token: str | None) -> None:
        if not is_loopback(config.host) and not token:
            raise ConfigError(f"web.host = {config.host!r} is not loopback, so the web server needs a token")
        self.config = config
        self.token = token if not is_loopback(config.host) else None
        self.allowed_origins = {o.lower() for o in config.allowed_origins}

    @web.middleware
    async def middleware(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        if self.token is None and not is_loopback(request.url.host or ""):
            return _refuse(403, f"Host {request.host!r} is not this machine: open the page as 127.0.0.1 or localhost")
        if self.token is not None:
            given = self._token_of(request)
            if given is None or not hmac.compare_digest(given, self.token):
                return _refuse(
                    401,
                    "this babi needs its access token: run `babi web url` on the robot's host "
                    "and open the URL it prints",
                )
        if _changes_state(request) and not self._origin_ok(request):
            return _refuse(403, f"origin {request.headers.get(hdrs.ORIGIN)!r} may not use this babi")
        if self.token is not None and "token" in request.query and _navigation(request):
            # A page opened from the printed URL: keep the token in a cookie and drop it from
            # the address bar (and from history, screenshots and Referer headers).
            found = web.HTTPFound(str(request.rel_url.without_query_params("token")))
            found.set_cookie(COOKIE, self.token, httponly=True, samesite="Strict", max_age=365 * 86400)
            _harden(found)
            return found
        response = await handler(request)
        _harden(response)
        return response

    def _token_of(self, request: web.Request) -> str | None:
        if "token" in request.query:
            return request.query["token"]
        auth = request.headers.get(hdrs.AUTHORIZATION, "")
        if auth.lower().startswith("bearer "):
            return auth[7:].strip()
        return request.cookies.get(COOKIE)

    def _origin_ok(self, request: web.Request) -> bool:
        """No Origin: not a browser page (curl, programs). Else the server's own or a listed one."""
        origin = request.headers.get(hdrs.ORIGIN)
        if origin is None:
            return True
        origin = origin.lower().rstrip("/")
        if origin in self.allowed_origins:
            return True
        parts = urlsplit(origin)
        return parts.scheme in ("http", "https") and parts.netloc == request.host.lower()


def _changes_state(request: web.Request) -> bool:
    """A websocket can do anything the control socket can; so can any non-GET."""
    if request.method not in (hdrs.METH_GET, hdrs.METH_HEAD, hdrs.METH_OPTIONS):
        return True
    return request.headers.get(hdrs.UPGRADE, "").lower() == "websocket"


def _navigation(request: web.Request) -> bool:
    return (
        request.method == hdrs.METH_GET
        and "text/html" in request.headers.get(hdrs.ACCEPT, "")
        and request.headers.get(hdrs.UPGRADE, "").lower() != "websocket"
    )


def _refuse(status: int, message: str) -> web.Response:
    response = web.json_response({"ok": False, "error": message}, status=status)
    _harden(response)
    return response


CSP = (
    "default-src 'self'; connect-src 'self'; img-src 'self' data:; style-src 'self'; "
    "script-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'self'"
)


def _harden(response: web.StreamResponse) -> None:
    if response.prepared:
        return
    response.headers.setdefault("Content-Security-Policy", CSP)
    response.headers.setdefault("X-Content-Type-Options", "nosniff")
    response.headers.setdefault("Referrer-Policy", "no-referrer")
    response.headers.setdefault("Cache-Control", "no-store")
