"""The emulator's frame log: one JSON line per accepted frame or discarded run.

Lines are flushed one by one so a test or another process tailing the file sees each
frame as soon as the emulator has it; ``mono`` is the absolute clock (``time.monotonic()``
behind a pty), so a host in another process can match its send times against it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import IO, Any

from babi.errors import ConfigError
from babi.protocol import MotorCode


class FrameLog:
    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        try:
            self._file: IO[str] | None = open(self.path, "w", encoding="utf-8", buffering=1)  # noqa: SIM115 - open for the log's lifetime, closed by close()
        except OSError as exc:
            raise ConfigError(f"cannot open frame log {str(self.path)!r}: {exc.strerror}") from None

    def frame(self, *, t: float, mono: float, code: MotorCode, state: dict[str, Any]) -> None:
        """`t` is seconds since the emulator started, `mono` the absolute clock."""
        self._write({"t": t, "mono": mono, "code": str(code), "state": state})

    def malformed(self, *, t: float, mono: float, data: bytes) -> None:
        self._write({"t": t, "mono": mono, "malformed": data.decode("ascii", "backslashreplace")})

    def _write(self, record: dict[str, Any]) -> None:
        if self._file is None:
            return
        self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> FrameLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Parse a frame log back (for tests and tools)."""
    with open(path, encoding="utf-8") as file:
        return [json.loads(line) for line in file if line.strip()]
