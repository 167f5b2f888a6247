"""The speech stage: replies spoken in order; interrupt cuts the current one and the queue."""

from __future__ import annotations

import asyncio

from babi.events import EventBus, SpeakingFinished, SpeakingStarted
from babi.pipeline import SpeechStage
from babi.speech.speaker import NullSpeaker


async def test_replies_are_spoken_in_order_with_events() -> None:
    bus, events = EventBus(), []
    bus.add_listener(events.append, SpeakingStarted, SpeakingFinished)
    speaker = NullSpeaker(realtime=False)
    stage = SpeechStage(speaker, bus)
    task = asyncio.create_task(stage.run())
    try:
        assert stage.say("one") and stage.say("two") and not stage.say("")
        async with asyncio.timeout(2):
            while len(events) < 4:
                await asyncio.sleep(0.01)
    finally:
        task.cancel()
        await asyncio.wait({task})
    assert speaker.spoken == ["one", "two"]
    assert [(type(e).__name__, e.text) for e in events] == [
        ("SpeakingStarted", "one"),
        ("SpeakingFinished", "one"),
        ("SpeakingStarted", "two"),
        ("SpeakingFinished", "two"),
    ]


async def test_interrupt_cuts_what_is_said_and_drops_the_queue() -> None:
    bus, events = EventBus(), []
    bus.add_listener(events.append, SpeakingFinished)
    speaker = NullSpeaker(realtime=True)
    stage = SpeechStage(speaker, bus)
    task = asyncio.create_task(stage.run())
    try:
        stage.say("a very long sentence that would take many seconds to say out loud, on and on")
        stage.say("never said")
        async with asyncio.timeout(2):
            while stage.speaking is None:
                await asyncio.sleep(0.005)
        await asyncio.wait_for(stage.interrupt(), 0.5)
        await asyncio.sleep(0.05)
    finally:
        task.cancel()
        await asyncio.wait({task})
    assert stage.speaking is None and stage.queue.empty()
    assert [e.interrupted for e in events] == [True]
    assert "never said" not in speaker.spoken


async def test_a_full_queue_refuses_instead_of_growing() -> None:
    stage = SpeechStage(NullSpeaker(realtime=False), EventBus(), maxsize=2)
    assert stage.say("a") and stage.say("b")
    assert not stage.say("c")
