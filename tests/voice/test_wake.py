"""The wake word: the in-process pymicro-wakeword detector on espeak-ng speech, and the gate."""

from __future__ import annotations

import asyncio

import pytest

from babi.config import WakeConfig
from babi.errors import ConfigError
from babi.voice.wake import MicroWakeDetector, WakeDetection, WakeGate

from .support import clip, needs_espeak

ON = WakeConfig(enabled=True, window_s=3.0)


async def detections(detector: MicroWakeDetector, pcm: bytes) -> list[WakeDetection]:
    found = []
    step = 960  # 30 ms frames, as the microphone gives them
    for i in range(0, len(pcm), step):
        found += await detector.process(pcm[i : i + step], (i + step) / 32000)
    return found


@needs_espeak
@pytest.mark.parametrize(("model", "phrase", "voice"), [("alexa", "alexa", "en"), ("okay_nabu", "okay nabu", "en-us")])
async def test_the_builtin_model_hears_its_word_once_and_not_other_speech(model: str, phrase: str, voice: str) -> None:
    async with MicroWakeDetector(model) as detector:
        said = clip(phrase, voice=voice, rate=160)
        found = await detections(detector, said.pcm)
        assert len(found) == 1
        assert said.speech_start < found[0].pos < said.speech_end + 0.5
    others = ["open", "dance please", "what is the weather like today", "tell me a joke", "hello babi", "stop"]
    async with MicroWakeDetector(model) as detector:
        pcm = b"".join(clip(text, voice=v).pcm for text in others for v in ("en-us", "en-gb"))
        assert await detections(detector, pcm) == []


async def gate_sees(gate: WakeGate, text: str, start: float, end: float, **kw) -> str | None:
    return await gate.admit(text, start, end, **kw)


async def test_off_lets_everything_through() -> None:
    assert await WakeGate(WakeConfig()).admit("dance", 0, 1) == "dance"


async def test_only_after_the_wake_word_and_for_the_window() -> None:
    gate = WakeGate(ON)
    assert await gate.admit("dance", 0.0, 1.0) is None
    gate.woke(WakeDetection("alexa", 2.0, "micro"))
    assert await gate.admit("alexa", 1.5, 2.1) is None  # the wake word's own utterance
    assert await gate.admit("dance", 3.0, 3.5) == "dance"
    assert await gate.admit("and sing", 6.0, 6.5) == "and sing"  # the window runs from the last one
    assert await gate.admit("close", 10.0, 10.5) is None
    assert (gate.wakes, gate.consumed, gate.refused) == (1, 1, 2)


async def test_wake_word_and_command_in_one_breath() -> None:
    gate = WakeGate(ON)
    gate.woke(WakeDetection("ok_nabu_v0.1", 1.0, "wyoming"))
    assert await gate.admit("okay nabu open up", 0.4, 1.8) == "open up"


async def test_the_stop_word_and_optionally_commands_need_no_wake_word() -> None:
    stop_only = WakeGate(ON, is_command=lambda t: t == "dance")
    assert await stop_only.admit("stop", 0, 1) == "stop"
    assert await stop_only.admit("dance", 0, 1) is None
    commands = WakeGate(WakeConfig(enabled=True, bypass="commands"), is_command=lambda t: t == "dance")
    assert await commands.admit("dance", 0, 1) == "dance"
    assert await commands.admit("how are you", 0, 1) is None
    strict = WakeGate(WakeConfig(enabled=True, bypass="none"))
    assert await strict.admit("stop", 0, 1) is None


async def test_a_late_remote_detection_is_waited_for() -> None:
    gate = WakeGate(ON)
    asyncio.get_running_loop().call_later(0.1, gate.woke, WakeDetection("alexa", 0.6, "wyoming"))
    assert await gate.admit("alexa open", 0.2, 1.4, wait_s=1.0) == "open"
    assert await gate.admit("never woke", 20.0, 21.0, wait_s=0.05) is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"model": "hey_siri"}, "not a built-in pymicro-wakeword model"),
        ({"enabled": True, "engine": "wyoming"}, "voice.wake.uri: is empty"),
        ({"bypass": "all"}, "voice.wake.bypass: must be one of"),
        ({"window_s": 0}, "voice.wake.window_s: must be > 0"),
    ],
)
def test_config_errors_name_the_key(kwargs, message) -> None:
    with pytest.raises(ConfigError, match=message):
        WakeConfig(**kwargs)
