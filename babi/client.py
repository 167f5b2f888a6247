"""Talking to a running daemon over its control socket (what `babi say` uses).

One request is one JSON line out and one JSON line back. The exchange is written once,
blocking, with the standard library's `socket` (the CLI then starts without asyncio);
`request` runs it on a worker thread for async callers.
"""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path
from typing import Any

from babi.errors import BabiError
from babi.paths import check_socket_owner, check_socket_path

MAX_REPLY = 1 << 20


class DaemonNotRunningError(BabiError):
    def __init__(self, path: Path) -> None:
        super().__init__(
            f"no babi daemon is listening on {path}. Start one with `babi run` "
            f"(or `systemctl start babi`), or point to it with --socket / $BABI_SOCKET"
        )
        self.path = path


def request_sync(path: Path, payload: dict[str, Any], *, timeout: float = 30.0) -> dict[str, Any]:
    """Send one request and return the reply object (``ok`` false replies are returned, not raised).

    Nothing is sent to a socket that another user may have put in place (`check_socket_owner`);
    a daemon whose accept backlog is full is tried again until `timeout`."""
    if not timeout > 0:
        raise BabiError(f"the timeout must be a positive number of seconds, got {timeout!r}")
    check_socket_path(path)
    check_socket_owner(path)
    deadline = time.monotonic() + timeout
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        _connect(sock, path, deadline, timeout)
        try:
            try:
                sock.sendall(json.dumps(payload, ensure_ascii=False).encode() + b"\n")
            except (BrokenPipeError, ConnectionResetError):
                pass  # a daemon at its connection cap answers busy and closes before reading
            reply = bytearray()
            while b"\n" not in reply:
                sock.settimeout(max(deadline - time.monotonic(), 1e-3))
                chunk = sock.recv(65536)
                if not chunk:
                    break
                reply += chunk
                if len(reply) > MAX_REPLY:
                    raise BabiError(f"the daemon's reply is over {MAX_REPLY // 1024} KiB")
        except TimeoutError:
            raise BabiError(f"the daemon did not answer within {timeout:g} s") from None
        except OSError as exc:
            raise BabiError(f"the connection to the daemon failed: {exc.strerror or exc}") from None
    line = bytes(reply).split(b"\n", 1)[0]
    if not line:
        raise BabiError("the daemon closed the connection without answering")
    try:
        answer = json.loads(line)
    except (UnicodeDecodeError, json.JSONDecodeError):
        answer = None
    if not isinstance(answer, dict):
        raise BabiError(f"the daemon sent something that is not a reply: {line[:200]!r}")
    return answer


def _connect(sock: socket.socket, path: Path, deadline: float, timeout: float) -> None:
    pause = 0.01
    while True:
        sock.settimeout(max(deadline - time.monotonic(), 1e-3))
        try:
            sock.connect(str(path))
            return
        except (FileNotFoundError, ConnectionRefusedError):
            raise DaemonNotRunningError(path) from None
        except PermissionError:
            raise BabiError(
                f"permission denied on {path}: the daemon's socket belongs to another user or group"
            ) from None
        except BlockingIOError:
            # EAGAIN: the daemon's accept backlog is full (it is overloaded or stuck).
            if time.monotonic() + pause >= deadline:
                raise BabiError(
                    f"the daemon at {path} is not accepting connections (its backlog stayed full for "
                    f"{timeout:g} s: overloaded or stuck); try again, or restart it"
                ) from None
            time.sleep(pause)
            pause = min(pause * 2, 0.2)
        except TimeoutError:
            raise BabiError(f"the daemon at {path} did not accept the connection within {timeout:g} s") from None
        except OSError as exc:
            raise BabiError(f"cannot connect to {path}: {exc.strerror or exc}") from None


async def request(path: Path, payload: dict[str, Any], *, timeout: float = 30.0) -> dict[str, Any]:
    """`request_sync` for async callers, on a worker thread."""
    import asyncio

    return await asyncio.to_thread(request_sync, path, payload, timeout=timeout)
