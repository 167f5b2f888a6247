"""Talking to a running daemon over its control socket (what `babi say` uses)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

from babi.errors import BabiError


class DaemonNotRunningError(BabiError):
    def __init__(self, path: Path) -> None:
        super().__init__(
            f"no babi daemon is listening on {path}. Start one with `babi run` "
            f"(or `systemctl start babi`), or point to it with --socket / $BABI_SOCKET"
        )
        self.path = path


async def request(path: Path, payload: dict[str, Any], *, timeout: float = 30.0) -> dict[str, Any]:
    """Send one request and return the reply object (``ok`` false replies are returned, not raised)."""
    try:
        reader, writer = await asyncio.wait_for(asyncio.open_unix_connection(str(path), limit=1 << 20), timeout)
    except (FileNotFoundError, ConnectionRefusedError):
        raise DaemonNotRunningError(path) from None
    except PermissionError:
        raise BabiError(f"permission denied on {path}: the daemon's socket belongs to another user or group") from None
    try:
        writer.write(json.dumps(payload, ensure_ascii=False).encode() + b"\n")
        await writer.drain()
        try:
            line = await asyncio.wait_for(reader.readline(), timeout)
        except TimeoutError:
            raise BabiError(f"the daemon did not answer within {timeout:g} s") from None
        if not line:
            raise BabiError("the daemon closed the connection without answering")
        reply = json.loads(line)
        if not isinstance(reply, dict):
            raise BabiError(f"the daemon sent something that is not a reply: {line[:200]!r}")
        return reply
    finally:
        writer.close()
