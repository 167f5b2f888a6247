"""Pyttsx3Speaker with the real pyttsx3 and espeak-ng; only the sound card is replaced
(by RecordingPlayer, which keeps the real WAV's timing)."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from babi.errors import SpeechError
from babi.speech import NullSpeaker, Pyttsx3Speaker, RecordingPlayer, SpeechConfig, create_speaker, start_speaker

pytest.importorskip("pyttsx3")


def _espeak_ok() -> bool:
    try:
        import pyttsx3

        pyttsx3.init()
        return True
    except Exception:
        return False


needs_espeak = pytest.mark.skipif(not _espeak_ok(), reason="libespeak-ng1 not installed")


@needs_espeak
async def test_speaks_through_player_and_waits_for_the_audio(events):
    player = RecordingPlayer()
    speaker = Pyttsx3Speaker(player=player, on_event=events)
    async with speaker:
        t0 = time.monotonic()
        await speaker.speak("Hello, I am BaBi.")
        elapsed = time.monotonic() - t0
        await speaker.speak("Okay!")
    first, second = player.records
    assert 0.8 < first.duration < 4.0, "a real synthesized sentence"
    assert elapsed >= first.duration
    assert second.duration < first.duration
    assert events.items == [
        ("speaking_started", "Hello, I am BaBi."),
        ("speaking_finished", "Hello, I am BaBi."),
        ("speaking_started", "Okay!"),
        ("speaking_finished", "Okay!"),
    ]
    assert not any(t.name == "babi-pyttsx3" for t in threading.enumerate()), "worker thread ended"


@needs_espeak
async def test_interrupt_silences_at_once_and_speaker_goes_on():
    player = RecordingPlayer()
    async with Pyttsx3Speaker(player=player) as speaker:
        task = asyncio.create_task(
            speaker.speak("This is a long sentence that BaBi will not be able to finish saying.")
        )
        while not player.records:
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.2)
        t0 = time.monotonic()
        await speaker.interrupt()
        await task
        assert time.monotonic() - t0 < 0.2
        assert player.records[0].stopped
        await speaker.speak("Still here.")
    assert len(player.records) == 2 and not player.records[1].stopped


@needs_espeak
async def test_one_engine_per_process():
    async with Pyttsx3Speaker(player=RecordingPlayer(realtime=False)):
        with pytest.raises(SpeechError, match="one engine per process"):
            await Pyttsx3Speaker().start()


async def test_engine_mode_waits_for_finished_callback_dummy_driver(events):
    async with Pyttsx3Speaker(driver="dummy", on_event=events) as speaker:
        await asyncio.wait_for(speaker.speak("hello dummy"), 10.0)
    assert [k for k, _ in events.items] == ["speaking_started", "speaking_finished"]


async def test_init_failure_is_a_clear_error_and_falls_back(caplog, events):
    speaker = Pyttsx3Speaker(driver="no_such_driver", on_event=events)
    with pytest.raises(SpeechError, match="pyttsx3 could not start.*no_such_driver"):
        await speaker.start()
    started = await start_speaker(Pyttsx3Speaker(driver="no_such_driver", on_event=events))
    assert isinstance(started, NullSpeaker)
    assert "speech off, text only" in caplog.text


async def test_speak_before_start_is_an_error():
    with pytest.raises(SpeechError, match="before start"):
        await Pyttsx3Speaker().speak("hi")


def test_factory_output_modes():
    assert create_speaker(SpeechConfig(output="player")).player is not None
    assert create_speaker(SpeechConfig(output="engine")).player is None


@needs_espeak
@pytest.mark.parametrize("delay", [0.0, 0.005, 0.03])
async def test_interrupt_during_synthesis_leaves_the_engine_usable(delay):
    # pyttsx3's espeak stop() from another thread can wedge runAndWait; babi must not.
    long_text = " ".join(["This is a long text that takes espeak a moment to synthesize."] * 20)
    player = RecordingPlayer(realtime=False)
    async with Pyttsx3Speaker(player=player, keep_time=False) as speaker:
        task = asyncio.create_task(speaker.speak(long_text))
        await asyncio.sleep(delay)
        t0 = time.monotonic()
        await speaker.interrupt()
        await task
        assert time.monotonic() - t0 < 0.1
        await asyncio.wait_for(speaker.speak("Short one after."), 10.0)
    assert player.records[-1].duration < 3.0


@needs_espeak
async def test_keeps_the_utterance_length_when_the_player_cannot_play(caplog):
    from babi.speech import SubprocessPlayer

    async with Pyttsx3Speaker(player=SubprocessPlayer(("babi-no-such-player",))) as speaker:
        t0 = time.monotonic()
        await speaker.speak("Hello, I am BaBi.")
        elapsed = time.monotonic() - t0
    assert 0.8 < elapsed < 4.0, "lasted as long as the synthesized audio"
    assert "not found on PATH" in caplog.text
