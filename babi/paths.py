"""Where babi's files live at run time: the control socket (and, later, state)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path


def default_socket_path(env: Mapping[str, str] | None = None) -> Path:
    """$BABI_SOCKET, else $RUNTIME_DIRECTORY/babi.sock (systemd), else
    $XDG_RUNTIME_DIR/babi/babi.sock, else /tmp/babi-$UID/babi.sock."""
    env = os.environ if env is None else env
    if env.get("BABI_SOCKET"):
        return Path(env["BABI_SOCKET"])
    if env.get("RUNTIME_DIRECTORY"):
        return Path(env["RUNTIME_DIRECTORY"].split(":")[0]) / "babi.sock"
    if env.get("XDG_RUNTIME_DIR"):
        return Path(env["XDG_RUNTIME_DIR"]) / "babi" / "babi.sock"
    return Path(f"/tmp/babi-{os.getuid()}") / "babi.sock"
