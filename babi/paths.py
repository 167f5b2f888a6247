"""Where babi's files live at run time, and which of them may be trusted: the control socket
and the state directory (kept apart from `babi.config`, so that a client command finds them
without loading the whole config).

What is said to BaBi goes through the socket (``babi say my pin is 1234``), so whoever
controls its directory can read it. The rules follow OpenSSH and systemd for runtime
directories: babi creates its own directory 0700, refuses a directory another user owns or
may write to, and the client checks who owns a socket before it sends anything.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Mapping
from pathlib import Path

from babi.errors import BabiError

SOCKET_NAME = "babi.sock"
SYSTEM_SOCKET = Path("/run/babi") / SOCKET_NAME
"""The system service's socket (``RuntimeDirectory=babi`` in packaging/babi.service)."""

MAX_SOCKET_PATH = 107
"""sun_path holds 108 bytes on Linux, the last one a NUL."""


class UnsafePathError(BabiError):
    """A socket or its directory that another user could have made or could replace."""


def _env(env: Mapping[str, str] | None) -> Mapping[str, str]:
    return os.environ if env is None else env


def fallback_dir(env: Mapping[str, str] | None = None) -> Path:
    """``$TMPDIR/babi-$UID`` (``/tmp/babi-$UID``): the directory of last resort, which must be ours alone."""
    return Path(_env(env).get("TMPDIR") or "/tmp") / f"babi-{os.geteuid()}"


def default_socket_path(env: Mapping[str, str] | None = None) -> Path:
    """Where a daemon listens: $BABI_SOCKET, else $RUNTIME_DIRECTORY/babi.sock (systemd), else
    $XDG_RUNTIME_DIR/babi/babi.sock, else $TMPDIR/babi-$UID/babi.sock (TMPDIR: /tmp)."""
    env = _env(env)
    if env.get("BABI_SOCKET"):
        return Path(env["BABI_SOCKET"])
    if env.get("RUNTIME_DIRECTORY"):
        return Path(env["RUNTIME_DIRECTORY"].split(":")[0]) / SOCKET_NAME
    if env.get("XDG_RUNTIME_DIR"):
        return Path(env["XDG_RUNTIME_DIR"]) / "babi" / SOCKET_NAME
    return fallback_dir(env) / SOCKET_NAME


def find_socket(env: Mapping[str, str] | None = None, *, system: Path = SYSTEM_SOCKET) -> Path:
    """Where a client looks: an explicit $BABI_SOCKET or $RUNTIME_DIRECTORY; else the user's own
    daemon's socket if there is one, else the system service's (`system`) if there is one;
    else where the user's daemon would listen (so the "not running" message names it)."""
    env = _env(env)
    own = default_socket_path(env)
    if env.get("BABI_SOCKET") or env.get("RUNTIME_DIRECTORY"):
        return own
    for candidate in (own, system):
        if candidate.is_socket():
            return candidate
    return own


def check_socket_path(path: Path) -> None:
    """A socket path the kernel can bind: `BabiError` naming the limit otherwise."""
    size = len(os.fsencode(path))
    if size > MAX_SOCKET_PATH:
        raise BabiError(
            f"the socket path {path} is {size} bytes long; a Unix socket path can have at most "
            f"{MAX_SOCKET_PATH} bytes: choose a shorter --socket (or daemon.socket)"
        )


def prepare_socket_dir(directory: Path, env: Mapping[str, str] | None = None) -> None:
    """Make `directory` (missing levels 0700) and check that no other user controls it.

    The fallback directory must be a real directory, ours, mode 0700 (another user may
    have made it first, to catch what is said). Any other directory must belong to us or
    root and not be writable by others, unless it is sticky (/tmp)."""
    private = directory == fallback_dir(env)
    _make_dirs(directory)
    try:
        st = os.lstat(directory) if private else os.stat(directory)
    except OSError as exc:
        raise BabiError(f"cannot use {directory} for the control socket: {exc.strerror}") from None
    me = os.geteuid()
    if private:
        problem = None
        if not stat.S_ISDIR(st.st_mode):
            problem = "is not a directory (a symlink?)"
        elif st.st_uid != me:
            problem = f"belongs to {_user(st.st_uid)}, not to you"
        elif st.st_mode & 0o077:
            problem = f"has mode {stat.S_IMODE(st.st_mode):04o}, so other users may use it"
        if problem:
            raise UnsafePathError(
                f"refusing to put the control socket in {directory}: it {problem}; another user could "
                f"replace the socket and read what is said to BaBi. Remove it (rm -r {directory}) if you "
                f"did not make it, or set XDG_RUNTIME_DIR, BABI_SOCKET or --socket to a private directory"
            )
        return
    problem = None
    if st.st_uid not in (me, 0):
        problem = f"belongs to {_user(st.st_uid)}"
    elif st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not st.st_mode & stat.S_ISVTX:
        problem = f"may be written by other users (mode {stat.S_IMODE(st.st_mode):04o})"
    if problem:
        raise UnsafePathError(
            f"refusing to put the control socket in {directory}: it {problem}, so another user could "
            f"replace the socket and read what is said to BaBi; choose a directory only you can write "
            f"(--socket or daemon.socket)"
        )


def check_socket_owner(path: Path, env: Mapping[str, str] | None = None) -> None:
    """Before a client sends anything: the socket belongs to us or root, or to the user who
    alone may write its directory (the system service in /run/babi). Nothing happens when
    there is no socket: connecting says that the daemon is not running."""
    try:
        st = os.lstat(path)
    except OSError:
        return
    if not stat.S_ISSOCK(st.st_mode):
        raise BabiError(f"{path} is not a socket, so no babi daemon listens there")
    if st.st_uid in (os.geteuid(), 0):
        return
    directory = path.parent
    trusted = False
    if directory != fallback_dir(env):
        try:
            dir_st = os.stat(directory)
        except OSError:
            dir_st = None
        trusted = (
            dir_st is not None and dir_st.st_uid == st.st_uid and not dir_st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
        )
    if not trusted:
        raise UnsafePathError(
            f"refusing to talk to {path}: the socket belongs to {_user(st.st_uid)}, not to you, root or "
            f"the service that owns {directory}; someone else may be listening. Remove it if you do not "
            f"know why it is there"
        )


def _make_dirs(directory: Path) -> None:
    missing: list[Path] = []
    current = directory
    while not os.path.lexists(current):
        missing.append(current)
        if current.parent == current:
            break
        current = current.parent
    if os.path.lexists(current) and not current.is_dir():
        raise BabiError(f"cannot make the socket directory {directory}: {current} is a file, not a directory")
    for level in reversed(missing):
        try:
            os.mkdir(level, 0o700)
        except FileExistsError:
            continue
        except OSError as exc:
            raise BabiError(f"cannot make the socket directory {level}: {exc.strerror}") from None


def _user(uid: int) -> str:
    try:
        import pwd

        return f"user {pwd.getpwuid(uid).pw_name} (uid {uid})"
    except (KeyError, ImportError):
        return f"uid {uid}"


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
