"""The JSON documents the design tool stores (case bases, designs): a schema name and a
version, checked the same way for each, so a corrupt or future file is a clear error."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from babi.errors import DesignError

MAX_DOCUMENT_BYTES = 4 * 1024 * 1024


def read_text(path: Path, *, kind: str, limit: int = MAX_DOCUMENT_BYTES) -> str:
    """The UTF-8 text of the regular file at `path`, read without following it into a FIFO
    or a device and without reading more than `limit` bytes: `DesignError` otherwise."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise DesignError(f"{path}: cannot read {kind}: {exc.strerror}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise DesignError(f"{path}: {kind} is not a regular file")
        data = os.read(fd, limit + 1)
    except OSError as exc:
        raise DesignError(f"{path}: cannot read {kind}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise DesignError(f"{path}: {kind} is over {limit // 1024} KiB; not a file babi wrote")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DesignError(f"{path}: {kind} is not UTF-8 text (byte {exc.start})") from None


def read_document(text: str, *, source: str, schema: str, version: int, kind: str) -> dict[str, Any]:
    """The parsed object, or a `DesignError` naming `source` and what is wrong with it,
    whatever the text holds (JSON nested thousands deep, numbers of thousands of digits)."""
    try:
        data = json.loads(text)
    except RecursionError:
        raise DesignError(f"{source}: {kind} is nested too deeply to be one babi wrote") from None
    except ValueError as exc:
        raise DesignError(f"{source}: {kind} is not valid JSON (corrupt?): {exc}") from None
    if not isinstance(data, dict) or data.get("schema") != schema:
        raise DesignError(f"{source}: not a babi {kind} (schema must be {schema!r})")
    found = data.get("version")
    if not isinstance(found, int) or isinstance(found, bool) or found < 1:
        raise DesignError(f"{source}: {kind} has no valid integer 'version'")
    if found > version:
        raise DesignError(
            f"{source}: {kind} version {found} is newer than this babi understands ({version}); "
            f"upgrade babi or use another file"
        )
    return data
