"""WavFileSpeaker with the real espeak-ng: files, durations, interrupts, errors."""

from __future__ import annotations

import asyncio
import logging
import shutil
import time
import wave

import pytest

from babi.errors import ConfigError, SpeechError
from babi.speech import NullSpeaker, SpeechConfig, WavFileSpeaker, create_speaker, espeak_wav, start_speaker

pytestmark = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng not installed")


def _params(path):
    with wave.open(str(path), "rb") as w:
        return w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()


async def test_each_utterance_is_a_valid_wav(tmp_path, events):
    speaker = WavFileSpeaker(tmp_path / "out", on_event=events)
    async with speaker:
        await speaker.speak("Hello, I am BaBi.")
        await speaker.speak("Okay!")
    files = sorted((tmp_path / "out").iterdir())
    assert [f.name for f in files] == ["0001-hello-i-am-babi.wav", "0002-okay.wav"]
    channels, width, rate, frames = _params(files[0])
    assert (channels, width, rate) == (1, 2, 22050)
    # The header is rewritten: the frame count is the real one, not espeak's placeholder.
    assert 0.5 < frames / rate < 3.0
    assert files[0].stat().st_size == 44 + frames * 2
    assert speaker.utterances[0].seconds == pytest.approx(frames / rate)
    assert [k for k, _ in events.items] == ["speaking_started", "speaking_finished"] * 2


async def test_chinese_voice_and_option_like_text(tmp_path):
    data = await espeak_wav("你好,我叫波比。", voice="cmn")
    assert data[:4] == b"RIFF" and len(data) > 10_000
    speaker = WavFileSpeaker(tmp_path)
    await speaker.start()
    await speaker.speak("--help me please")
    assert speaker.utterances[0].seconds > 0.5, "the text was spoken, not taken for an option"


async def test_realtime_lasts_the_audio_and_interrupt_cuts_it(tmp_path, events):
    speaker = WavFileSpeaker(tmp_path, realtime=True, on_event=events)
    await speaker.start()
    task = asyncio.create_task(speaker.speak("This is a rather long sentence that takes a few seconds to say."))
    while not speaker.utterances:
        await asyncio.sleep(0.01)
    t0 = time.monotonic()
    await speaker.interrupt()
    await task
    assert time.monotonic() - t0 < 0.2
    assert speaker.utterances[0].seconds > 2.0
    assert events.items[-1][0] == "speaking_finished"


async def test_bad_voice_is_a_speech_error(tmp_path):
    speaker = WavFileSpeaker(tmp_path, voice="nosuchvoice")
    await speaker.start()
    with pytest.raises(SpeechError, match="nosuchvoice.*does not exist"):
        await speaker.speak("hello")


async def test_missing_espeak_falls_back_to_text_only(tmp_path, caplog, events):
    speaker = WavFileSpeaker(tmp_path, executable="espeak-ng-not-installed", on_event=events)
    with pytest.raises(SpeechError, match="espeak-ng-not-installed not found"):
        await speaker.start()
    caplog.set_level(logging.WARNING)
    started = await start_speaker(speaker)
    assert isinstance(started, NullSpeaker)
    assert "speech off, text only" in caplog.text
    started.realtime = False
    await started.speak("still talking")
    assert events.items[0] == ("speaking_started", "still talking")


def test_create_speaker_by_name(tmp_path):
    assert isinstance(create_speaker(SpeechConfig(engine="wavfile", wav_dir=str(tmp_path))), WavFileSpeaker)
    assert isinstance(create_speaker(SpeechConfig(engine="null")), NullSpeaker)
    with pytest.raises(ConfigError, match="speech.engine: must be one of .*got 'festival'"):
        create_speaker(SpeechConfig(engine="festival"))
    from babi.config import parse_config

    with pytest.raises(ConfigError, match="speech.rate_wpm: must be a whole number"):
        parse_config('[speech]\nrate_wpm = "fast"\n')
    with pytest.raises(ConfigError, match="speech.rate_wpm: must be > 0"):
        parse_config("[speech]\nrate_wpm = 0\n")
    with pytest.raises(ConfigError, match="speech.colour: unknown key"):
        parse_config('[speech]\ncolour = "blue"\n')
    assert parse_config('[speech]\nplayer_command = ["paplay"]\n').speech.player_command == ("paplay",)
