from __future__ import annotations

import wave
from pathlib import Path

import pytest


@pytest.fixture
def short_wav(tmp_path: Path) -> Path:
    """A real 0.4 s silent PCM WAV file."""
    path = tmp_path / "short.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(22050)
        w.writeframes(b"\0\0" * int(0.4 * 22050))
    return path


class Events:
    """An on_event callback that records (kind, text, loop time)."""

    def __init__(self) -> None:
        self.items: list[tuple[str, str]] = []

    def __call__(self, kind: str, text: str) -> None:
        self.items.append((kind, text))


@pytest.fixture
def events() -> Events:
    return Events()
