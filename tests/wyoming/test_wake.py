"""babi's wake word client against the real wyoming-openwakeword server (its own venv,
NumPy 1.x), through the voice front end and the wake gate; the server killed mid-stream
-> the local pymicro-wakeword model hears the next wake word."""

from __future__ import annotations

import logging
from pathlib import Path

from babi.config import WakeConfig
from babi.intents import IntentMatcher, command_phrases
from babi.voice.asr import AsrConfig
from babi.voice.capture import PcmBufferSource
from babi.voice.frontend import Heard, VoiceFrontEnd
from babi.voice.wake import FallbackWake, MicroWakeDetector, WakeGate, WakeTap
from babi.wyoming.wake_client import WyomingWakeDetector
from tests.support.clips import silence
from tests.voice.support import clip, needs_espeak

from .services import Service

pytestmark = needs_espeak

WAKE = ("alexa", "en", 160)
"""A wake word both openWakeWord and pymicro-wakeword hear in espeak-ng's voice (measured)."""


async def run(pcm: bytes, detector, config: WakeConfig, model_path: Path, at=None) -> tuple[list[str], WakeGate]:
    matcher = IntentMatcher()
    gate = WakeGate(config, is_command=lambda text: matcher.match(text).is_command)
    acted: list[str] = []

    async def on_heard(heard: Heard) -> None:
        text = await gate.admit(heard.text, heard.pos_speech_start, heard.pos_speech_end, wait_s=0.5)
        if text is not None:
            acted.append(text)

    source = PcmBufferSource(pcm, frame_ms=30, realtime=True)
    if at is not None:
        source = _Hook(source, at)
    tapped = WakeTap(source, detector, gate.woke)
    front = VoiceFrontEnd(tapped, None, AsrConfig(model_path=model_path), commands=command_phrases(), on_heard=on_heard)
    await front.run()
    return acted, gate


class _Hook:
    def __init__(self, source, at) -> None:
        self.source, self.at, self.frame_ms = source, at, source.frame_ms

    async def __aenter__(self):
        await self.source.__aenter__()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.source.__aexit__(*exc)

    async def __aiter__(self):
        async for frame in self.source:
            self.at(frame.pos)
            yield frame


async def test_openwakeword_wakes_babi_and_the_window_closes(oww: Service, model_path: Path) -> None:
    config = WakeConfig(enabled=True, engine="wyoming", model="alexa", uri=oww.uri, window_s=2.0)
    pcm = clip("dance").pcm + clip(*WAKE).pcm + clip("open").pcm + silence(2.5) + clip("close").pcm + clip("stop").pcm
    acted, gate = await run(pcm, WyomingWakeDetector(oww.uri, ["alexa"]), config, model_path)
    assert acted == ["open", "stop"]
    assert gate.wakes == 1 and gate.consumed == 1 and gate.refused == 2


async def test_commands_may_bypass_the_wake_word(oww: Service, model_path: Path) -> None:
    config = WakeConfig(enabled=True, engine="wyoming", model="alexa", uri=oww.uri, bypass="commands")
    pcm = clip("dance").pcm + clip("what is the weather like today").pcm
    acted, gate = await run(pcm, WyomingWakeDetector(oww.uri, ["alexa"]), config, model_path)
    assert acted == ["dance"] and gate.refused == 1


async def test_service_killed_mid_stream_the_local_model_hears_the_wake_word(
    oww: Service, model_path: Path, caplog
) -> None:
    config = WakeConfig(enabled=True, engine="wyoming", model="alexa", uri=oww.uri, window_s=3.0)
    pcm = silence(1.0) + clip(*WAKE).pcm + clip("open").pcm
    detector = FallbackWake(
        WyomingWakeDetector(oww.uri, ["alexa"], timeout_s=1.0), MicroWakeDetector("alexa"), retry_s=60
    )

    def at(pos: float) -> None:
        if pos >= 0.5:
            oww.kill()

    with caplog.at_level(logging.WARNING, logger="babi.voice.wake"):
        acted, gate = await run(pcm, detector, config, model_path, at=at)
    assert acted == ["open"]
    assert detector.failing and gate.wakes == 1
    assert sum("local wake word model listens" in r.getMessage() for r in caplog.records) == 1
