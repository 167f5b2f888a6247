"""How babi's log lines look, in a terminal and in systemd's journal, and how floods are held back.

Under systemd, stderr goes to journald, which stamps each line itself and reads a ``<N>``
syslog priority from its start (``SyslogLevelPrefix=``, on by default); with that prefix
``journalctl -p warning`` finds babi's warnings. systemd says it is there by setting
``JOURNAL_STREAM`` to the device and inode of the stream it connected, which is compared
with our stderr, so a shell that merely inherited the variable gets ordinary lines.

A message that repeats (a client hammering the socket, a device that keeps failing) is
let through a few times per window and then counted instead of written: a misbehaving
peer must not be able to fill the disk through the log.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TextIO

TERMINAL_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"

_PRIORITY = ((logging.CRITICAL, 2), (logging.ERROR, 3), (logging.WARNING, 4), (logging.INFO, 6))


def syslog_priority(levelno: int) -> int:
    """The syslog priority journald files a record under (2 crit .. 7 debug)."""
    for threshold, priority in _PRIORITY:
        if levelno >= threshold:
            return priority
    return 7


def is_journal_stream(stream: TextIO, env: Mapping[str, str] | None = None) -> bool:
    """True when `stream` is the journal stream systemd handed us (systemd.exec(5), $JOURNAL_STREAM)."""
    value = (os.environ if env is None else env).get("JOURNAL_STREAM", "")
    device, _, inode = value.partition(":")
    if not (device.isdigit() and inode.isdigit()):
        return False
    try:
        st = os.fstat(stream.fileno())
    except (OSError, ValueError, AttributeError):
        return False
    return (st.st_dev, st.st_ino) == (int(device), int(inode))


class JournalFormatter(logging.Formatter):
    """``<N>logger: message``, with the prefix on every line so a traceback keeps its priority."""

    def __init__(self) -> None:
        super().__init__("%(name)s: %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        prefix = f"<{syslog_priority(record.levelno)}>"
        return "\n".join(prefix + line for line in super().format(record).splitlines() or [""])


@dataclass(slots=True)
class _Window:
    start: float
    count: int = 1
    muted: int = 0


class RepeatFilter(logging.Filter):
    """Lets `burst` records with the same text (`template_burst` with the same logger, level
    and message template, whatever the arguments) through per `window_s`; the rest are
    counted, and the count is added to the first one let through after the window."""

    def __init__(
        self,
        *,
        burst: int = 5,
        template_burst: int = 50,
        window_s: float = 60.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self.limits = (burst, template_burst)
        self.window_s = window_s
        self.clock = clock
        self.muted_total = 0
        self._windows: dict[tuple[str, int, str, bool], _Window] = {}

    def filter(self, record: logging.LogRecord) -> bool:
        template = record.msg if isinstance(record.msg, str) else type(record.msg).__name__
        try:
            text = record.getMessage()
        except Exception:
            text = template
        now = self.clock()
        notes = []
        for key, limit in (
            ((record.name, record.levelno, text, True), self.limits[0]),
            ((record.name, record.levelno, template, False), self.limits[1]),
        ):
            window = self._windows.get(key)
            if window is None or now - window.start >= self.window_s:
                if len(self._windows) >= 1024:
                    self._forget(now)
                self._windows[key] = _Window(now)
                if window is not None and window.muted:
                    notes.append(f"{window.muted} more like this were not logged")
                continue
            window.count += 1
            if window.count == limit + 1:
                notes.append(f"repeating: more like this are muted for up to {self.window_s:g} s")
            elif window.count > limit:
                window.muted += 1
                self.muted_total += 1
                return False
        if notes:
            record.msg = f"{template} [{'; '.join(notes)}]"
        return True

    def _forget(self, now: float) -> None:
        for key, window in list(self._windows.items()):
            if now - window.start >= self.window_s:
                del self._windows[key]
        if len(self._windows) >= 1024:
            self._windows.clear()


def setup_logging(level: int, *, stream: TextIO | None = None, env: Mapping[str, str] | None = None) -> logging.Handler:
    """One stderr handler on the root logger: journal lines under systemd, timestamped
    lines elsewhere, floods muted either way."""
    stream = stream if stream is not None else sys.stderr
    handler = logging.StreamHandler(stream)
    formatter = JournalFormatter() if is_journal_stream(stream, env) else logging.Formatter(TERMINAL_FORMAT)
    handler.setFormatter(formatter)
    handler.addFilter(RepeatFilter())
    root = logging.getLogger()
    root.addHandler(handler)
    root.setLevel(level)
    return handler
