"""The intent stage: the pipeline's entry, where a stop never waits for anything."""

from __future__ import annotations

import asyncio

from babi.chat.openai import OpenAIChat
from babi.events import MotionAborted, MotionFinished, MotionStarted, SpeakingFinished
from babi.intents import Command

from .conftest import MakeBench, wait_for


async def test_a_command_plays_its_motion_and_answers(bench: MakeBench) -> None:
    b = await bench()
    reply = await b.say("open")
    assert (reply.intent, reply.command, reply.motion, reply.text) == ("command", "open", "open", "Hello, I am BaBi.")
    assert reply.spoken
    await wait_for(lambda: any(isinstance(e, MotionFinished) for e in b.events), 8)
    assert b.codes()[-1][1] == "00000+" and b.transport.emulator.state()["height_mm"] > 160


async def test_chat_goes_on_to_the_chat_stage(bench: MakeBench) -> None:
    b = await bench()
    reply = await b.say("Can I chat with you?")
    assert reply.intent == "chat" and reply.text == "Of course you can!" and reply.motion is None
    assert not any(isinstance(e, MotionStarted) for e in b.events)


async def test_stop_acts_at_once_whatever_is_pending(bench: MakeBench, chat_server) -> None:
    """A dance plays, a chat question waits on a slow server, the answer to it and speech are
    pending: "stop" reaches the motors and the speaker within 50 ms all the same, and what
    was pending is then answered in text only."""
    server = await chat_server()
    server.mode = "slow"
    b = await bench(backend=OpenAIChat(server.base_url, "m", timeout_s=10))
    loop = asyncio.get_running_loop()
    dancing = await b.say("dance")
    assert dancing.motion == "dance"
    question = b.intents.submit("what is the tallest mountain", source="test")
    await wait_for(lambda: len(server.requests) == 1)
    b.speech.say("a long sentence that is still being spoken when the stop comes in, and goes on")
    await wait_for(lambda: b.speech.speaking is not None)
    t0 = loop.time()
    stop = b.intents.submit("stop", source="test")
    reply = await stop.reply
    stopped_after = loop.time() - t0
    assert reply.command == "stop"
    assert stopped_after < 0.05, f"stop took {stopped_after * 1000:.1f} ms"
    assert b.codes()[-1][1] == "00000+" and b.transport.emulator.motors.is_stop
    assert any(isinstance(e, MotionAborted) and e.motion == "dance" for e in b.events)
    assert any(isinstance(e, SpeakingFinished) and e.interrupted for e in b.events)
    server.release.set()  # the slow answer now arrives, after the stop
    answer = await question.reply
    assert answer.interrupted and not answer.spoken and answer.motion is None
    assert "you said" in answer.text
    await asyncio.sleep(0.1)
    assert b.speech.speaking is None and b.codes()[-1][1] == "00000+"


async def test_stop_is_not_queued_behind_a_full_queue_of_utterances(bench: MakeBench, chat_server) -> None:
    server = await chat_server()
    server.mode = "slow"
    b = await bench(backend=OpenAIChat(server.base_url, "m", timeout_s=10))
    pending = [b.intents.submit(f"tell me about the number {i}", source="test") for i in range(5)]
    await wait_for(lambda: len(server.requests) == 1)
    reply = await asyncio.wait_for(b.intents.submit("stop", source="test").reply, 0.5)
    assert reply.command == "stop"
    server.release.set()
    answers = await asyncio.gather(*(p.reply for p in pending))
    assert all(a.interrupted and not a.spoken for a in answers)


async def test_a_command_that_does_not_preempt_waits_for_the_running_motion(bench: MakeBench) -> None:
    wave = Command("wave", {"en": ("wave",)}, {"en": "Hi!"}, "rotation", preempt=False)
    b = await bench(commands=[wave])
    await b.say("dance")
    await asyncio.sleep(0.5)
    reply = await b.say("wave")
    assert reply.motion == "rotation"
    await wait_for(lambda: any(isinstance(e, MotionFinished) and e.motion == "rotation" for e in b.events), 15)
    started = [e.motion for e in b.events if isinstance(e, MotionStarted)]
    assert started == ["dance", "rotation"]
    assert not any(isinstance(e, MotionAborted) for e in b.events)  # the dance ran to its end
    finished = {e.motion: e.t for e in b.events if isinstance(e, MotionFinished)}
    assert finished["dance"] <= next(e.t for e in b.events if isinstance(e, MotionStarted) and e.motion == "rotation")


async def test_a_preempting_command_aborts_the_running_motion(bench: MakeBench) -> None:
    b = await bench(policy="queue")
    spin = Command("spin_now", {"en": ("spin now",)}, {}, "rotation", preempt=True)
    b = await bench(commands=[spin], policy="queue")
    await b.say("dance")
    await asyncio.sleep(0.3)
    await b.say("spin now")
    await wait_for(lambda: any(isinstance(e, MotionStarted) and e.motion == "rotation" for e in b.events))
    assert any(isinstance(e, MotionAborted) and e.motion == "dance" for e in b.events)


async def test_a_command_with_no_body_says_so(bench: MakeBench) -> None:
    b = await bench()
    b.transport.drop(ConnectionError("unplugged"))
    await wait_for(lambda: not b.body.body_connected)
    b.transport.refuse(1000)
    reply = await b.say("dance")
    assert reply.text == "My body is not connected." and reply.motion is None
