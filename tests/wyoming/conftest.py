"""Fixtures: real Wyoming servers on loopback, started and killed by the tests."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.voice.support import MODEL, REQUIRED

from .services import Service, babi_serve, plain


@pytest.fixture
def model_path() -> Path:
    if MODEL is None:
        if REQUIRED:
            pytest.fail("BABI_REQUIRE_MODEL is set but no vosk model is installed (babi model download en)")
        pytest.skip("no vosk model installed: babi model download en")
    return MODEL


def _run(service: Service) -> Iterator[Service]:
    service.start()
    try:
        yield service
    finally:
        service.stop()


@pytest.fixture
def babi_asr(model_path: Path) -> Iterator[Service]:
    yield from _run(babi_serve("asr"))


@pytest.fixture
def babi_tts() -> Iterator[Service]:
    yield from _run(babi_serve("tts"))


@pytest.fixture
def plain_asr(model_path: Path) -> Iterator[Service]:
    yield from _run(plain("asr"))


@pytest.fixture
def plain_tts() -> Iterator[Service]:
    yield from _run(plain("tts"))


@pytest.fixture
def oww() -> Iterator[Service]:
    from .services import ensure_openwakeword_venv, openwakeword

    ensure_openwakeword_venv()
    yield from _run(openwakeword())
