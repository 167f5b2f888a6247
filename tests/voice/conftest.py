"""Fixtures for the voice tests (helpers live in `support`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from .support import MODEL, REQUIRED, Collector


@pytest.fixture
def model_path() -> Path:
    if MODEL is None:
        if REQUIRED:
            pytest.fail("BABI_REQUIRE_MODEL is set but no vosk model is installed (babi model download en)")
        pytest.skip("no vosk model installed: run `scripts/fetch-vosk-model` (babi model download en)")
    return MODEL


@pytest.fixture
def collector() -> Collector:
    return Collector()
