"""The control socket: JSON lines over a Unix domain socket, one reply per request.

Requests are objects with a ``type``: ``say`` (``text``), ``stop``, ``status``, ``motion``
(``name``). Every reply has ``ok``; a failure has ``error`` too. Whatever arrives - garbage,
a line over 64 KiB, half a request, an unknown type - gets an error reply and the daemon
carries on; clients are served concurrently.
"""

from __future__ import annotations

import asyncio
import contextlib
import grp
import json
import logging
import os
import socket
import stat
from collections.abc import Awaitable, Callable, Mapping
from pathlib import Path
from typing import Any

from babi.errors import BabiError

log = logging.getLogger(__name__)

MAX_REQUEST = 64 * 1024
Handler = Callable[[dict[str, Any]], Awaitable[dict[str, Any]]]


class ControlError(BabiError):
    """A request that cannot be served (bad shape, unknown type)."""


class SocketInUseError(BabiError):
    """Another daemon already listens on the socket path."""


class ControlServer:
    def __init__(self, path: Path, handlers: dict[str, Handler], *, group: str = "") -> None:
        self.path = path
        self.handlers = handlers
        self.group = group
        self._server: asyncio.Server | None = None
        self._clients: set[asyncio.Task[None]] = set()

    async def start(self) -> None:
        self.path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        if self.path.exists() or self.path.is_symlink():
            if await _is_listening(self.path):
                raise SocketInUseError(
                    f"another babi daemon is already listening on {self.path}; stop it "
                    f"(babi stop / systemctl stop babi) or use --socket"
                )
            if not stat.S_ISSOCK(self.path.lstat().st_mode):
                raise BabiError(f"{self.path} exists and is not a socket; remove it or choose another --socket")
            self.path.unlink()
        mode = 0o660 if self.group else 0o600
        old = os.umask(0o777 ^ mode)
        try:
            self._server = await asyncio.start_unix_server(
                self._serve, path=str(self.path), limit=MAX_REQUEST + 1, backlog=512
            )
        finally:
            os.umask(old)
        os.chmod(self.path, mode)
        if self.group:
            try:
                os.chown(self.path, -1, grp.getgrnam(self.group).gr_gid)
            except (KeyError, PermissionError) as exc:
                log.warning("cannot give %s to group %s: %s", self.path, self.group, exc)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            for task in list(self._clients):
                task.cancel()
            await asyncio.gather(*self._clients, return_exceptions=True)
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 1.0)
            self._server = None
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._clients.add(task)
        try:
            while True:
                try:
                    line = await reader.readuntil(b"\n")
                except asyncio.IncompleteReadError as exc:
                    if exc.partial.strip():
                        await _write(writer, _error("incomplete request: the connection closed before the newline"))
                    return
                except asyncio.LimitOverrunError:
                    await _write(writer, _error(f"request too large (over {MAX_REQUEST // 1024} KiB); closing"))
                    return
                if not line.strip():
                    continue
                reply = await self._dispatch(line)
                await _write(writer, reply)
        except (ConnectionError, BrokenPipeError):
            return
        finally:
            self._clients.discard(task)
            with contextlib.suppress(Exception):
                writer.close()

    async def _dispatch(self, line: bytes) -> dict[str, Any]:
        if len(line) > MAX_REQUEST:
            return _error(f"request too large (over {MAX_REQUEST // 1024} KiB)")
        try:
            request = json.loads(line)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            return _error(f"not a JSON request: {exc}")
        return await dispatch(self.handlers, request)


async def dispatch(handlers: Mapping[str, Handler], request: object) -> dict[str, Any]:
    """One request to its handler, and the reply: the control socket and the web server
    (`babi.web`) both serve requests through here."""
    if not isinstance(request, dict):
        return _error('a request must be a JSON object like {"type": "say", "text": "open"}')
    kind = request.get("type")
    handler = handlers.get(kind) if isinstance(kind, str) else None
    if handler is None:
        return _error(f"unknown request type {kind!r} (known: {', '.join(sorted(handlers))})")
    try:
        reply = await handler(request)
    except BabiError as exc:
        return _error(str(exc))
    except asyncio.CancelledError:
        raise
    except Exception as exc:
        log.exception("request %r failed", kind)
        return _error(f"internal error: {type(exc).__name__}: {exc}")
    return {"ok": True, **reply}


def _error(message: str) -> dict[str, Any]:
    return {"ok": False, "error": message}


async def _write(writer: asyncio.StreamWriter, reply: dict[str, Any]) -> None:
    writer.write(json.dumps(reply, ensure_ascii=False).encode() + b"\n")
    await writer.drain()


async def _is_listening(path: Path) -> bool:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.setblocking(False)
    try:
        await asyncio.wait_for(asyncio.get_running_loop().sock_connect(sock, str(path)), 1.0)
    except (OSError, TimeoutError):
        return False
    finally:
        sock.close()
    return True


def require_str(request: dict[str, Any], key: str, *, max_len: int = 4000) -> str:
    value = request.get(key)
    if not isinstance(value, str) or not value.strip():
        raise ControlError(f"{request.get('type')!r} needs a non-empty string {key!r}")
    if len(value) > max_len:
        raise ControlError(f"{key!r} is too long ({len(value)} characters, at most {max_len})")
    return value
