"""The face stage follows the bus: an answer's emotion sets the face, speaking moves the mouth."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from babi.config import FaceConfig
from babi.errors import ConfigError
from babi.events import EventBus, FaceChanged, ReplyReady, SpeakingFinished, SpeakingStarted
from babi.motions import MotionLibrary
from babi.pipeline import FaceStage


async def test_replies_and_speech_drive_the_face(tmp_path: Path) -> None:
    out = tmp_path / "face.svg"
    bus, seen = EventBus(), []
    bus.add_listener(seen.append, FaceChanged)
    face = FaceStage(FaceConfig(output=str(out)), bus)
    face.load(MotionLibrary.builtin())
    task = asyncio.create_task(face.run())
    try:
        async with asyncio.timeout(2):
            while not out.exists():
                await asyncio.sleep(0.01)
        neutral = out.read_text()
        await asyncio.sleep(0.05)  # the subscription is live once run() waits on it
        bus.publish(ReplyReady(t=0, text="Oh no, sorry.", intent="chat", command=None, motion=None, emotion="sadness"))
        bus.publish(SpeakingStarted(t=0, text="Oh no, sorry."))
        async with asyncio.timeout(2):
            while len(seen) < 2 or "<animate" not in out.read_text():
                await asyncio.sleep(0.01)
        talking = out.read_text()
        bus.publish(SpeakingFinished(t=0, text="Oh no, sorry."))
        async with asyncio.timeout(2):
            while len(seen) < 3:
                await asyncio.sleep(0.01)
    finally:
        task.cancel()
        await asyncio.wait({task})
    # The answer's emotion while it is spoken, then back to the neutral design.
    assert [(e.emotion, e.speaking) for e in seen] == [("sadness", False), ("sadness", True), ("pleasure", False)]
    assert talking != neutral and "<animate" in talking
    assert face.status()["emotion"] == "pleasure"


async def test_an_answer_without_an_emotion_shows_the_neutral_face() -> None:
    bus, seen = EventBus(), []
    bus.add_listener(seen.append, FaceChanged)
    face = FaceStage(FaceConfig(neutral="surprise"), bus)
    face.load(MotionLibrary.builtin())
    task = asyncio.create_task(face.run())
    try:
        await asyncio.sleep(0.05)
        bus.publish(ReplyReady(t=0, text="Grr.", intent="chat", command=None, motion=None, emotion="anger"))
        bus.publish(ReplyReady(t=0, text="Hello, I am BaBi.", intent="command", command="open", motion="open"))
        bus.publish(SpeakingStarted(t=0, text="Grr."))
        bus.publish(SpeakingFinished(t=0, text="Grr."))  # not the latest answer: the face stays
        async with asyncio.timeout(2):
            while len(seen) < 4:
                await asyncio.sleep(0.01)
    finally:
        task.cancel()
        await asyncio.wait({task})
    assert [e.emotion for e in seen] == ["anger", "surprise", "surprise", "surprise"]


def test_the_emotion_of_an_answer_comes_from_its_words() -> None:
    face = FaceStage(FaceConfig(lexicon={"surprise": ("gosh",)}), EventBus())
    assert face.tag("I am very happy to meet you.") == "pleasure"
    assert face.tag("Gosh!") == "surprise"
    assert face.tag("The sky is blue.") is None


def test_an_unknown_neutral_design_is_a_config_error() -> None:
    face = FaceStage(FaceConfig(neutral="boredom"), EventBus())
    with pytest.raises(ConfigError, match="face.neutral = 'boredom' is not a stored design"):
        face.load(MotionLibrary.builtin())
