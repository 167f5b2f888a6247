"""Fixtures for the voice tests (helpers live in `support`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from .support import MODEL, Collector


@pytest.fixture
def model_path() -> Path:
    if MODEL is None:
        pytest.skip("no vosk model installed: run `scripts/fetch-vosk-model` (babi model download en)")
    return MODEL


@pytest.fixture
def collector() -> Collector:
    return Collector()
