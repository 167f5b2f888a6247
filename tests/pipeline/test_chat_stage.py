"""The chat stage: skills first, then the backend; the answer's emotion; a stop overtakes it."""

from __future__ import annotations

from babi.config import FaceConfig
from babi.events import EventBus, MotionStarted
from babi.intents import Intent
from babi.motions import MotionLibrary
from babi.pipeline import FaceStage

from .conftest import MakeBench, wait_for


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


async def test_an_answer_carries_its_emotion_and_plays_its_motion_when_asked(bench: MakeBench) -> None:
    face = FaceStage(FaceConfig(play_motion=True), EventBus())
    b = await bench(emotions=face)
    face.load(b.body.motions)
    reply = await b.say("Are you happy?")
    assert reply.emotion == "pleasure" and reply.motion == "emotion_pleasure"
    await wait_for(lambda: any(isinstance(e, MotionStarted) and e.motion == "emotion_pleasure" for e in b.events))


async def test_without_play_motion_an_emotion_moves_nothing(bench: MakeBench) -> None:
    face = FaceStage(FaceConfig(play_motion=False), EventBus())
    b = await bench(emotions=face)
    face.load(MotionLibrary.builtin())
    reply = await b.say("Are you happy?")
    assert reply.emotion == "pleasure" and reply.motion is None
    assert not any(isinstance(e, MotionStarted) for e in b.events)
