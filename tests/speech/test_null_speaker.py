"""Speaker behaviour shared by every engine, shown on NullSpeaker: order, interrupts, events."""

from __future__ import annotations

import asyncio
import logging
import time

import pytest

from babi.speech import NullSpeaker, Speaker, estimate_duration


def test_estimate_duration_counts_words_and_characters():
    assert estimate_duration("one two three four five six", wpm=120) == pytest.approx(3.0)
    assert estimate_duration("你好我叫波比", cjk_per_s=3.0) == pytest.approx(2.0)
    assert estimate_duration("") == 0


async def test_realtime_speak_takes_the_estimated_time(events):
    speaker = NullSpeaker(wpm=600, on_event=events)
    assert isinstance(speaker, Speaker)
    async with speaker:
        t0 = time.monotonic()
        await speaker.speak("Hello, I am BaBi.")
        elapsed = time.monotonic() - t0
    assert elapsed == pytest.approx(estimate_duration("Hello, I am BaBi.", 600), abs=0.1)
    assert events.items == [("speaking_started", "Hello, I am BaBi."), ("speaking_finished", "Hello, I am BaBi.")]
    assert speaker.spoken == ["Hello, I am BaBi."]


async def test_utterances_do_not_overlap(events):
    speaker = NullSpeaker(wpm=6000, on_event=events)
    await asyncio.gather(*(speaker.speak(f"sentence number {i}") for i in range(4)))
    kinds = [k for k, _ in events.items]
    assert kinds == ["speaking_started", "speaking_finished"] * 4
    assert speaker.spoken == [f"sentence number {i}" for i in range(4)]


async def test_interrupt_stops_current_and_drops_waiting(events):
    speaker = NullSpeaker(wpm=30, on_event=events)
    tasks = [asyncio.create_task(speaker.speak(f"a long sentence {i}")) for i in range(3)]
    await asyncio.sleep(0.05)
    assert speaker.speaking == "a long sentence 0"
    t0 = time.monotonic()
    await speaker.interrupt()
    await asyncio.gather(*tasks)
    assert time.monotonic() - t0 < 0.1
    assert speaker.speaking is None
    assert speaker.spoken == ["a long sentence 0"]
    assert events.items == [("speaking_started", "a long sentence 0"), ("speaking_finished", "a long sentence 0")]
    speaker.wpm = 6000
    await speaker.speak("still here")
    assert speaker.spoken[-1] == "still here"


async def test_outer_cancellation_propagates_and_finishes_the_event(events):
    speaker = NullSpeaker(wpm=30, on_event=events)
    task = asyncio.create_task(speaker.speak("you will be cancelled"))
    await asyncio.sleep(0.02)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert events.items[-1] == ("speaking_finished", "you will be cancelled")


async def test_failing_callback_is_logged_not_raised(caplog):
    def broken(kind, text):
        raise RuntimeError("face crashed")

    speaker = NullSpeaker(realtime=False, on_event=broken)
    await speaker.speak("hello")
    assert speaker.spoken == ["hello"]
    assert "speech event callback failed" in caplog.text


async def test_blank_text_says_nothing(events):
    speaker = NullSpeaker(realtime=False, on_event=events)
    await speaker.speak("   ")
    assert events.items == [] and speaker.spoken == []


async def test_text_is_logged(caplog):
    caplog.set_level(logging.INFO, logger="babi.speech")
    await NullSpeaker(realtime=False).speak("Okay!")
    assert "say: Okay!" in caplog.text
