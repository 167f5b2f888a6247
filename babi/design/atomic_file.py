"""Replace a file so that a crash at any moment leaves the old or the new content, never a mix.

The new bytes go to a temporary file in the same directory (same file system, so the rename is
atomic), are fsynced, then `os.replace`d over the target; the directory is fsynced too so the
rename itself survives a power cut. A writer killed half way leaves its temporary file; the
name holds the writer's pid (``.NAME.PID.XXXX.tmp``), so whoever opens the file next can
tell such orphans from a live writer's file and remove them (`remove_stale_temps`).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path


def write_atomic(path: str | Path, data: bytes) -> None:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(target.parent)


LEGACY_TEMP_AGE_S = 60.0
"""A temporary file without a pid in its name (babi before 0.2) older than this is an orphan."""


def remove_stale_temps(path: str | Path) -> int:
    """Remove the temporary files that writers of `path` left when they died; returns how many.

    A file whose writer still runs (its pid is alive) is left alone."""
    target = Path(path)
    prefix = f".{target.name}."
    removed = 0
    try:
        candidates = [p for p in target.parent.iterdir() if p.name.startswith(prefix) and p.name.endswith(".tmp")]
    except OSError:
        return 0
    for tmp in candidates:
        pid_text = tmp.name[len(prefix) :].split(".", 1)[0]
        if pid_text.isdigit():
            if _running(int(pid_text)):
                continue
        else:
            try:
                if time.time() - tmp.lstat().st_mtime < LEGACY_TEMP_AGE_S:
                    continue
            except OSError:
                continue
        try:
            tmp.unlink()
            removed += 1
        except OSError:
            pass
    return removed


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
