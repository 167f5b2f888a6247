"""Bounded records of what happened, for a daemon that runs for months.

Every per-request record a long-lived object keeps (the emulator's frames, what a speaker
said, what a player played) is a `History`: a plain list to read (tests compare it with
lists, slice it, index it from the end) that forgets its oldest items past `maxlen`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeVar

T = TypeVar("T")


class History(list[T]):
    """A list that keeps its newest `maxlen` items (it may hold up to a quarter more between
    trims, so that appending stays O(1) on average)."""

    def __init__(self, items: Iterable[T] = (), *, maxlen: int) -> None:
        if maxlen < 1:
            raise ValueError(f"maxlen must be at least 1, got {maxlen}")
        super().__init__(items)
        self.maxlen = maxlen
        self._slack = max(1, maxlen // 4)
        self.dropped = 0
        """How many items were forgotten."""
        self._trim(force=True)

    def append(self, item: T) -> None:
        super().append(item)
        self._trim()

    def extend(self, items: Iterable[T]) -> None:
        super().extend(items)
        self._trim()

    def _trim(self, *, force: bool = False) -> None:
        excess = len(self) - self.maxlen
        if excess > 0 and (force or excess >= self._slack):
            del self[:excess]
            self.dropped += excess
