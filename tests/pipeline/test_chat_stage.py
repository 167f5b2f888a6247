"""The chat stage: skills first, then the backend; the answer's emotion; a stop overtakes it."""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path

import pytest

from babi.config import FaceConfig
from babi.design.genes import Genes
from babi.design.store import Design, DesignStore
from babi.events import EventBus, MotionStarted
from babi.intents import Intent
from babi.motions import MotionLibrary
from babi.pipeline import FaceStage

from .conftest import Bench, MakeBench, wait_for


class Weather:
    name = "weather"

    def __init__(self) -> None:
        self.heard: list[str] = []

    async def handle(self, text: str, intent: Intent) -> str | None:
        self.heard.append(intent.text)
        return "It is sunny." if "weather" in intent.text else None


class Broken:
    name = "broken"

    async def handle(self, text: str, intent: Intent) -> str | None:
        raise RuntimeError("skill bug")


async def test_skills_answer_first_and_a_broken_one_is_skipped(bench: MakeBench) -> None:
    weather = Weather()
    b = await bench(skills=[Broken(), weather])
    assert (await b.say("How is the weather?")).text == "It is sunny."
    assert (await b.say("Can I chat with you?")).text == "Of course you can!"  # the built-in responder
    assert weather.heard == ["how is the weather", "can i chat with you"]


async def test_history_keeps_the_conversation(bench: MakeBench) -> None:
    b = await bench()
    await b.say("Can I chat with you?")
    await b.say("Are you happy?")
    assert [t.user for t in b.chat.history] == ["Can I chat with you?", "Are you happy?"]


async def opened(b: Bench) -> None:
    assert (await b.say("open")).motion == "open"
    await wait_for(lambda: b.body.is_open(), timeout=10)


async def test_an_answer_carries_its_emotion_and_plays_its_motion_when_asked(bench: MakeBench) -> None:
    face = FaceStage(FaceConfig(play_motion=True), EventBus())
    b = await bench(emotions=face)
    face.load(b.body.motions)
    await opened(b)
    reply = await b.say("Are you happy?")
    assert reply.emotion == "pleasure" and reply.motion == "emotion_pleasure"
    await wait_for(lambda: any(isinstance(e, MotionStarted) and e.motion == "emotion_pleasure" for e in b.events))


async def test_a_closed_body_does_not_emote(bench: MakeBench, caplog: pytest.LogCaptureFixture) -> None:
    face = FaceStage(FaceConfig(play_motion=True), EventBus())
    b = await bench(emotions=face)
    face.load(b.body.motions)
    with caplog.at_level(logging.INFO, logger="babi.pipeline.chat"):
        reply = await b.say("Are you happy?")
    assert reply.emotion == "pleasure" and reply.motion is None
    assert "emotion motion emotion_pleasure skipped: the body is not open" in caplog.text
    assert not any(isinstance(e, MotionStarted) for e in b.events)
    assert b.transport.state()["form"] == "closed"


async def test_every_shipped_emotion_comes_from_a_built_in_answer(bench: MakeBench) -> None:
    face = FaceStage(FaceConfig(play_motion=False), EventBus())
    b = await bench(emotions=face)
    face.load(MotionLibrary.builtin())
    asked = {
        "pleasure": ["Are you happy?", "你高兴吗?"],
        "sadness": ["What is the capital of Atlantis?", "Goodbye!"],
        "anger": ["I hate you!", "我讨厌你"],
        "surprise": ["Guess what!", "你猜怎么着"],
    }
    for emotion, questions in asked.items():
        for question in questions:
            assert (await b.say(question)).emotion == emotion, question


async def test_a_design_saved_while_running_is_used_at_once(bench: MakeBench, tmp_path: Path) -> None:
    store = DesignStore(tmp_path / "designs")
    face = FaceStage(FaceConfig(play_motion=True), EventBus(), store=store)
    b = await bench(emotions=face)
    face.load(b.body.motions)
    before = b.body.motions["emotion_surprise"].timeline()
    saved = Design("surprise", Genes((9, 5, 9, 5, 5, 9, 2, 9, 2, 9)))
    store.save(saved)
    face.design_saved(store.load("surprise"))
    assert face.designs["surprise"].genes == saved.genes
    after = b.body.motions["emotion_surprise"].timeline()
    assert after != before and after == saved.motion().timeline()
    # and one saved behind the daemon's back (another studio) is found within a second
    other = Design("anger", Genes((1, 1, 1, 1, 1, 1, 5, 5, 5, 5)))
    store.save(other)
    await asyncio.sleep(1.05)
    assert (await b.say("I hate you")).emotion == "anger"
    assert face.designs["anger"].genes == other.genes


async def test_without_play_motion_an_emotion_moves_nothing(bench: MakeBench) -> None:
    face = FaceStage(FaceConfig(play_motion=False), EventBus())
    b = await bench(emotions=face)
    face.load(MotionLibrary.builtin())
    reply = await b.say("Are you happy?")
    assert reply.emotion == "pleasure" and reply.motion is None
    assert not any(isinstance(e, MotionStarted) for e in b.events)
