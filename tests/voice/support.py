"""Helpers for the voice tests: the real vosk model and espeak-ng speech clips.

Tests that need the model take the `model_path` fixture (or the `needs_model` mark, which
uses it): it skips with the command that installs the model, or fails when
``BABI_REQUIRE_MODEL`` is set, as scripts/test (CI) sets it.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import pytest

from babi.errors import ModelError
from babi.voice.model import resolve_model_path
from tests.support.clips import Clip, espeak_available, make_clip


def _model() -> Path | None:
    try:
        return resolve_model_path(None, "en")
    except ModelError:
        return None


MODEL = _model()
REQUIRED = bool(os.environ.get("BABI_REQUIRE_MODEL"))
"""Set by scripts/test (CI): there a missing model fails the voice tests instead of skipping them."""

needs_model = pytest.mark.usefixtures("model_path")
"""Skips without the model, fails without it when BABI_REQUIRE_MODEL is set (tests/voice/conftest.py)."""
needs_espeak = pytest.mark.skipif(not espeak_available(), reason="espeak-ng is not installed (apt install espeak-ng)")


@functools.cache
def clip(
    text: str,
    voice: str = "en-us",
    rate: int = 160,
    snr_db: float | None = None,
    seed: int = 0,
    lead_s: float = 0.5,
    tail_s: float = 1.0,
) -> Clip:
    """espeak-ng speech with silence (and noise) around it, cached for the session."""
    return make_clip(text, voice=voice, rate=rate, snr_db=snr_db, seed=seed, lead_s=lead_s, tail_s=tail_s)


class Collector:
    """An `on_heard` that keeps what it is given."""

    def __init__(self) -> None:
        self.heard: list = []

    async def __call__(self, heard: object) -> None:
        self.heard.append(heard)

    @property
    def texts(self) -> list[str]:
        return [h.text for h in self.heard]


def word_overlap(expected: str, got: str) -> float:
    """Share of `expected`'s words found in `got` (the small model's free text is not exact)."""
    want = expected.lower().replace("'", " ").split()
    have = set(got.lower().replace("'", " ").split())
    return sum(w in have for w in want) / len(want)


def contains_command(text: str, commands: tuple[str, ...]) -> bool:
    return any(f" {c} " in f" {text} " for c in commands)
