"""Where babi's files live at run time: the control socket and the state directory.

Kept apart from `babi.config`, so that a client command (`babi reminders`) finds them
without loading the whole config."""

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


def resolve_state_dir(configured: str = "", base_dir: Path | None = None, env: Mapping[str, str] | None = None) -> Path:
    """$BABI_STATE_DIR beats daemon.state_dir (`configured`, relative to `base_dir`) beats
    $STATE_DIRECTORY (systemd's StateDirectory=) beats the user state dir."""
    env = os.environ if env is None else env
    if env.get("BABI_STATE_DIR"):
        return Path(env["BABI_STATE_DIR"]).expanduser()
    if configured:
        path = Path(os.path.expanduser(configured))
        return path if path.is_absolute() else (base_dir or Path.cwd()) / path
    if env.get("STATE_DIRECTORY"):
        return Path(env["STATE_DIRECTORY"].split(":")[0])
    import platformdirs

    return Path(platformdirs.user_state_dir("babi"))
