"""The control socket: JSON lines over a Unix domain socket, one reply per request line.

Requests are objects with a ``type``: ``say`` (``text``), ``stop``, ``status``, ``motion``
(``name``), ``listen`` (``path``). Every reply has ``ok``; a failure has ``error`` too.
Every line that arrives gets exactly one answer - garbage, JSON nested a thousand deep,
a 5000-digit number, a blank line, a line over 64 KiB, half a request, an unknown type -
and the daemon carries on.

The socket is claimed before the daemon touches anything else (a lock file next to it,
held for the daemon's life), so a second `babi run` on the same path leaves the first
one's socket and body alone. Connections are capped (`daemon.max_connections`; the rest
are answered busy at once), and one that stays idle for `daemon.idle_timeout_s` is closed,
so idle or stuck clients cannot use up the daemon's file descriptors.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import fcntl
import grp
import json
import logging
import math
import os
import socket
import stat
from collections.abc import Awaitable, Callable, Mapping
from pathlib import Path
from typing import Any

from babi.errors import BabiError
from babi.paths import check_socket_path, prepare_socket_dir
from babi.tasks import Spawn

log = logging.getLogger(__name__)

MAX_REQUEST = 64 * 1024
MAX_INT_DIGITS = 30
Handler = Callable[[dict[str, Any]], Awaitable[dict[str, Any]]]

_OUT_OF_RESOURCES = {errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM}
_REFUSED_LINGER_S = 1.0
_REFUSED_LINGER_MAX = 256


class ControlError(BabiError):
    """A request that cannot be served (bad shape, unknown type)."""


class SocketInUseError(BabiError):
    """Another daemon already listens on the socket path."""


def decode_request(line: bytes | str) -> dict[str, Any]:
    """One request line as an object, or `ControlError` saying what is wrong with it.

    Whatever the bytes, this returns or raises `ControlError`, never anything else: every
    front door (the socket, the web server, MQTT) can answer a bad request the same way."""
    if len(line) > MAX_REQUEST:
        raise ControlError(f"request too large (over {MAX_REQUEST // 1024} KiB)")
    if not line.strip():
        raise ControlError('empty request: send one JSON object per line, like {"type": "status"}')
    try:
        request = json.loads(line, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_no_constant)
    except RecursionError:
        raise ControlError("not a JSON request: nested too deeply") from None
    except (UnicodeDecodeError, ValueError) as exc:
        if isinstance(exc, ControlError):
            raise
        raise ControlError(f"not a JSON request: {exc}") from None
    if not isinstance(request, dict):
        raise ControlError('a request must be a JSON object like {"type": "say", "text": "open"}')
    return request


def _parse_int(text: str) -> int:
    if len(text) > MAX_INT_DIGITS:
        raise ControlError(f"not a JSON request: a number with {len(text)} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ControlError(f"not a JSON request: the number {text[:20]} is out of range")
    return value


def _no_constant(name: str) -> Any:
    raise ControlError(f"not a JSON request: {name} is not a JSON number")


async def dispatch(handlers: Mapping[str, Handler], request: object) -> dict[str, Any]:
    """One request to its handler, and the reply: the control socket and the web server
    (`babi.web`) both serve requests through here."""
    if not isinstance(request, dict):
        return _error('a request must be a JSON object like {"type": "say", "text": "open"}')
    kind = request.get("type")
    handler = handlers.get(kind) if isinstance(kind, str) else None
    if handler is None:
        shown = repr(kind) if isinstance(kind, str | None) else f"of type {type(kind).__name__}"
        return _error(f"unknown request type {shown[:100]} (known: {', '.join(sorted(handlers))})")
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


class ControlServer:
    def __init__(
        self,
        path: Path,
        handlers: dict[str, Handler],
        *,
        group: str = "",
        max_connections: int = 32,
        idle_timeout_s: float = 30.0,
        spawn: Spawn | None = None,
    ) -> None:
        self.path = path
        self.handlers = handlers
        self.group = group
        self.max_connections = max_connections
        self.idle_timeout_s = idle_timeout_s
        self.refused = 0
        """Connections answered busy because `max_connections` were open."""
        self._spawn = spawn
        self._sock: socket.socket | None = None
        self._lock_fd: int | None = None
        self._bound: tuple[int, int] | None = None
        self._accepting: asyncio.Task[Any] | None = None
        self._clients: set[asyncio.Task[None]] = set()
        self._refused_open: set[socket.socket] = set()

    @property
    def lock_path(self) -> Path:
        return self.path.with_name(self.path.name + ".lock")

    @property
    def connections(self) -> int:
        return len(self._clients)

    async def claim(self) -> None:
        """Take the socket path, or refuse without touching it: check it, lock it, remove a
        stale socket a killed daemon left. The daemon calls this before it opens the body;
        the socket itself appears at `start`, when requests can be served."""
        if self._lock_fd is not None:
            return
        check_socket_path(self.path)
        prepare_socket_dir(self.path.parent)
        self._lock()
        try:
            self._replace_stale()
        except BaseException:
            self._unlock()
            raise

    async def start(self) -> None:
        """Serve requests (claiming the path first if that was not done)."""
        await self.claim()
        self._bind()
        assert self._sock is not None
        self._sock.listen(min(socket.SOMAXCONN, 512))
        coro = self._accept_loop(self._sock)
        self._accepting = (
            self._spawn(coro, "control") if self._spawn else asyncio.create_task(coro, name="babi-control")
        )

    async def close(self) -> None:
        """Stop serving; remove the socket only if it is still the one this server bound."""
        if self._accepting is not None:
            self._accepting.cancel()
            await asyncio.wait({self._accepting})
            self._accepting = None
        for task in list(self._clients):
            task.cancel()
        if self._clients:
            await asyncio.wait(set(self._clients))
        for conn in self._refused_open:
            conn.close()
        self._refused_open.clear()
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        if self._bound is not None:
            try:
                st = os.lstat(self.path)
            except FileNotFoundError:
                pass
            else:
                if (st.st_dev, st.st_ino) == self._bound:
                    self.path.unlink()
            self._bound = None
        self._unlock()

    # --- claiming the path -------------------------------------------------------------

    def _lock(self) -> None:
        try:
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o600)
        except OSError as exc:
            raise BabiError(f"cannot create {self.lock_path} (next to the socket): {exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.read(fd, 32).decode(errors="replace").strip()
            os.close(fd)
            raise SocketInUseError(self._in_use(pid)) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def _in_use(self, pid: str = "") -> str:
        who = f"babi daemon (pid {pid})" if pid.isdigit() else "babi daemon"
        return (
            f"another {who} is already running on {self.path}; this one does not start. "
            f"End that daemon first (Ctrl-C in its terminal, `systemctl stop babi`"
            f"{f', or kill {pid}' if pid.isdigit() else ''}), or start this one with another --socket"
        )

    def _replace_stale(self) -> None:
        try:
            st = os.lstat(self.path)
        except FileNotFoundError:
            return
        if not stat.S_ISSOCK(st.st_mode):
            raise BabiError(f"{self.path} exists and is not a socket; remove it or choose another --socket")
        if _is_listening(self.path):
            raise SocketInUseError(self._in_use())
        self.path.unlink()

    def _bind(self) -> None:
        mode = 0o660 if self.group else 0o600
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM | socket.SOCK_CLOEXEC)
        old = os.umask(0o777 ^ mode)
        try:
            sock.bind(str(self.path))
        except OSError as exc:
            sock.close()
            raise BabiError(f"cannot create the control socket {self.path}: {exc.strerror or exc}") from None
        finally:
            os.umask(old)
        sock.setblocking(False)
        os.chmod(self.path, mode)
        st = os.lstat(self.path)
        self._bound = (st.st_dev, st.st_ino)
        self._sock = sock
        if self.group:
            try:
                os.chown(self.path, -1, grp.getgrnam(self.group).gr_gid)
            except (KeyError, PermissionError) as exc:
                log.warning("cannot give %s to group %s: %s", self.path, self.group, exc)

    # --- serving -----------------------------------------------------------------------

    async def _accept_loop(self, server: socket.socket) -> None:
        loop = asyncio.get_running_loop()
        pause = 0.05
        while True:
            try:
                conn, _ = await loop.sock_accept(server)
            except OSError as exc:
                if exc.errno not in _OUT_OF_RESOURCES:
                    raise
                log.warning(
                    "control socket: cannot accept a connection (%s); %d open, trying again in %g s",
                    exc.strerror,
                    len(self._clients),
                    pause,
                )
                await asyncio.sleep(pause)
                pause = min(pause * 2, 1.0)
                continue
            pause = 0.05
            if len(self._clients) >= self.max_connections:
                self._refuse(conn)
                continue
            task = asyncio.create_task(self._serve_socket(conn), name="babi-control-client")
            self._clients.add(task)
            task.add_done_callback(self._clients.discard)

    def _refuse(self, conn: socket.socket) -> None:
        self.refused += 1
        log.warning(
            "control socket: %d connections are open (daemon.max_connections); answering busy", self.max_connections
        )
        try:
            conn.setblocking(False)
            conn.send(
                _encode(
                    _error(
                        f"busy: {self.max_connections} connections to the daemon are open "
                        "(daemon.max_connections); try again in a moment"
                    )
                )
            )
            conn.shutdown(socket.SHUT_WR)
        except OSError:
            conn.close()
            return
        # Closed a moment later, not at once: a client that writes its request after the
        # answer arrived would otherwise get a broken pipe instead of reading "busy".
        if len(self._refused_open) >= _REFUSED_LINGER_MAX:
            conn.close()
            return
        self._refused_open.add(conn)

        def close() -> None:
            self._refused_open.discard(conn)
            conn.close()

        asyncio.get_running_loop().call_later(_REFUSED_LINGER_S, close)

    async def _serve_socket(self, conn: socket.socket) -> None:
        try:
            reader, writer = await asyncio.open_unix_connection(sock=conn, limit=MAX_REQUEST + 1)
        except OSError:
            conn.close()
            return
        try:
            await self._serve(reader, writer)
        except (ConnectionError, TimeoutError):
            pass
        finally:
            writer.close()
            with contextlib.suppress(Exception):
                async with asyncio.timeout(1.0):
                    await writer.wait_closed()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        buffer = bytearray()
        while True:
            end = buffer.find(b"\n")
            if end < 0:
                if len(buffer) > MAX_REQUEST:
                    await self._write(writer, _error(f"request too large (over {MAX_REQUEST // 1024} KiB); closing"))
                    return
                try:
                    async with asyncio.timeout(self.idle_timeout_s):
                        chunk = await reader.read(MAX_REQUEST)
                except TimeoutError:
                    if buffer.strip():
                        await self._write(
                            writer,
                            _error(f"the request did not end (no newline) within {self.idle_timeout_s:g} s; closing"),
                        )
                    return
                if not chunk:
                    if buffer.strip():
                        await self._write(
                            writer, _error("incomplete request: the connection closed before the newline")
                        )
                    return
                buffer += chunk
                continue
            line = bytes(buffer[:end])
            del buffer[: end + 1]
            await self._write(writer, await self.serve_line(line))

    async def serve_line(self, line: bytes) -> dict[str, Any]:
        """The reply to one request line (without its newline)."""
        try:
            request = decode_request(line)
        except ControlError as exc:
            return _error(str(exc))
        return await dispatch(self.handlers, request)

    async def _write(self, writer: asyncio.StreamWriter, reply: dict[str, Any]) -> None:
        writer.write(_encode(reply))
        async with asyncio.timeout(self.idle_timeout_s):
            await writer.drain()


def _error(message: str) -> dict[str, Any]:
    return {"ok": False, "error": message}


def _encode(reply: dict[str, Any]) -> bytes:
    # A lone surrogate (from a "\ud800" escape) becomes the same escape again: still JSON.
    return json.dumps(reply, ensure_ascii=False).encode("utf-8", "backslashreplace") + b"\n"


def _is_listening(path: Path) -> bool:
    # A non-blocking connect to a Unix socket answers at once: connected, EAGAIN (someone
    # listens but the backlog is full) or ECONNREFUSED (nobody: a stale file).
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.setblocking(False)
        try:
            sock.connect(str(path))
        except BlockingIOError:
            return True
        except OSError:
            return False
    return True


def require_str(request: dict[str, Any], key: str, *, max_len: int = 4000) -> str:
    value = request.get(key)
    if not isinstance(value, str) or not value.strip():
        raise ControlError(f"{_kind(request)} needs a non-empty string {key!r}")
    if len(value) > max_len:
        raise ControlError(f"{key!r} is too long ({len(value)} characters, at most {max_len})")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise ControlError(f"{key!r} is not valid text (it holds a lone surrogate)") from None
    return value


def optional_str(request: dict[str, Any], key: str, default: str, *, max_len: int = 100) -> str:
    if key not in request:
        return default
    return require_str(request, key, max_len=max_len)


def optional_bool(request: dict[str, Any], key: str, default: bool) -> bool:
    value = request.get(key, default)
    if not isinstance(value, bool):
        raise ControlError(f"{key!r} must be true or false, got {type(value).__name__}")
    return value


def _kind(request: dict[str, Any]) -> str:
    kind = request.get("type")
    return repr(kind[:50]) if isinstance(kind, str) else "the request"
