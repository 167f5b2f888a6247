"""Where the socket goes and whom a client trusts; another local user plays the attacker (uid 65534)."""

from __future__ import annotations

import os
import socket
import stat
from pathlib import Path

import pytest

from babi.errors import BabiError
from babi.paths import (
    UnsafePathError,
    check_socket_owner,
    default_socket_path,
    fallback_dir,
    find_socket,
    prepare_socket_dir,
)

OTHER_UID = 65534

needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="making a file another user's needs root")


def env_for(tmp_path: Path) -> dict[str, str]:
    return {"TMPDIR": str(tmp_path)}


def test_the_fallback_is_made_private(tmp_path: Path) -> None:
    env = env_for(tmp_path)
    path = default_socket_path(env)
    assert path == tmp_path / f"babi-{os.geteuid()}" / "babi.sock"
    prepare_socket_dir(path.parent, env)
    assert stat.S_IMODE(os.lstat(path.parent).st_mode) == 0o700


def test_a_world_writable_fallback_is_refused_with_the_fix(tmp_path: Path) -> None:
    env = env_for(tmp_path)
    directory = fallback_dir(env)
    directory.mkdir()
    directory.chmod(0o777)
    with pytest.raises(UnsafePathError, match=r"mode 0777.*rm -r"):
        prepare_socket_dir(directory, env)


@needs_root
def test_a_fallback_made_by_another_user_is_refused(tmp_path: Path) -> None:
    env = env_for(tmp_path)
    directory = fallback_dir(env)
    directory.mkdir(mode=0o700)
    os.chown(directory, OTHER_UID, OTHER_UID)
    with pytest.raises(UnsafePathError, match=f"uid {OTHER_UID}"):
        prepare_socket_dir(directory, env)


def test_a_symlinked_fallback_is_refused(tmp_path: Path) -> None:
    env = env_for(tmp_path)
    target = tmp_path / "elsewhere"
    target.mkdir(mode=0o700)
    fallback_dir(env).symlink_to(target)
    with pytest.raises(UnsafePathError, match="not a directory"):
        prepare_socket_dir(fallback_dir(env), env)


def test_other_directories_must_not_be_writable_by_others_unless_sticky(tmp_path: Path) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    with pytest.raises(UnsafePathError, match="written by other users"):
        prepare_socket_dir(shared)
    shared.chmod(0o1777)
    prepare_socket_dir(shared)  # like /tmp: others cannot replace what we make there


def test_a_file_in_the_way_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(BabiError, match="is a file, not a directory"):
        prepare_socket_dir(tmp_path / "file" / "sub")


def _socket_at(path: Path) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(path))
    sock.listen()
    return sock


@needs_root
def test_the_client_refuses_another_users_socket_in_the_fallback(tmp_path: Path) -> None:
    env = env_for(tmp_path)
    directory = fallback_dir(env)
    directory.mkdir()
    directory.chmod(0o777)
    os.chown(directory, OTHER_UID, OTHER_UID)
    path = directory / "babi.sock"
    with _socket_at(path):
        os.chown(path, OTHER_UID, OTHER_UID)
        with pytest.raises(UnsafePathError, match="refusing to talk"):
            check_socket_owner(path, env)


@needs_root
def test_the_client_trusts_a_service_socket_in_the_services_own_directory(tmp_path: Path) -> None:
    run = tmp_path / "run" / "babi"
    run.mkdir(parents=True)
    run.chmod(0o750)
    os.chown(run, OTHER_UID, OTHER_UID)
    path = run / "babi.sock"
    with _socket_at(path):
        os.chown(path, OTHER_UID, OTHER_UID)
        check_socket_owner(path, env_for(tmp_path))
        run.chmod(0o770)  # the group could swap it now
        with pytest.raises(UnsafePathError):
            check_socket_owner(path, env_for(tmp_path))


def test_a_client_finds_the_system_service_socket(tmp_path: Path) -> None:
    env = env_for(tmp_path)
    system = tmp_path / "run" / "babi.sock"
    system.parent.mkdir()
    assert find_socket(env, system=system) == default_socket_path(env)  # nothing anywhere: name the own path
    with _socket_at(system):
        assert find_socket(env, system=system) == system
        own = default_socket_path(env)
        prepare_socket_dir(own.parent, env)
        with _socket_at(own):
            assert find_socket(env, system=system) == own  # the user's own daemon comes first
    assert find_socket({**env, "BABI_SOCKET": "/x/y.sock"}, system=system) == Path("/x/y.sock")
