"""babi's Wyoming TTS client against real servers: `babi serve tts`, and a server built
only from the wyoming package's classes; a service killed mid-utterance -> the local voice."""

from __future__ import annotations

import asyncio
import io
import logging
import wave

import pytest
from wyoming.audio import AudioChunk, AudioStart, AudioStop
from wyoming.client import AsyncClient
from wyoming.error import Error
from wyoming.tts import Synthesize

from babi.errors import SpeechError
from babi.speech.espeak import espeak_wav
from babi.speech.fallback import FallbackSpeaker
from babi.speech.player import RecordingPlayer
from babi.speech.speaker import NullSpeaker
from babi.wyoming.asr_client import describe
from babi.wyoming.tts_client import WyomingSpeaker
from tests.mqtt.broker import free_port
from tests.voice.support import needs_espeak

from .services import Service, plain

pytestmark = needs_espeak

TEXT = "Hello, I am BaBi."


def wav_seconds(data: bytes) -> float:
    with wave.open(io.BytesIO(data)) as w:
        return w.getnframes() / w.getframerate()


async def test_describe_babi_serve_tts(babi_tts: Service) -> None:
    info = await describe(babi_tts.uri, 5.0)
    [program] = info.tts
    assert program.name == "babi-espeak" and program.installed and program.version
    voices = {v.name: v for v in program.voices}
    assert "en-us" in voices and voices["en-us"].languages == ["en-us"]
    assert voices["en-us"].attribution.name == "eSpeak NG"
    assert len(voices) > 50 and not info.asr


async def test_babi_serve_tts_speaks_and_refuses_bad_requests_on_one_connection(babi_tts: Service) -> None:
    async with AsyncClient.from_uri(babi_tts.uri) as client:
        await client.write_event(Synthesize(text="").event())
        error = await asyncio.wait_for(client.read_event(), 5)
        assert Error.is_type(error.type) and "empty" in Error.from_event(error).text
        await client.write_event(Synthesize(text=TEXT).event())
        start = AudioStart.from_event(await asyncio.wait_for(client.read_event(), 5))
        pcm = b""
        while True:
            event = await asyncio.wait_for(client.read_event(), 5)
            if AudioStop.is_type(event.type):
                break
            pcm += AudioChunk.from_event(event).audio
    local = await espeak_wav(TEXT, voice="en")
    assert len(pcm) / (start.rate * start.width * start.channels) == pytest.approx(wav_seconds(local), rel=0.05)


@pytest.mark.parametrize("server", ["babi", "plain"])
async def test_the_remote_voice_is_played_by_babis_player(server: str, babi_tts: Service, plain_tts: Service) -> None:
    service = babi_tts if server == "babi" else plain_tts
    player = RecordingPlayer(realtime=False)
    speaker = WyomingSpeaker(service.uri, player, voice="en-us", timeout_s=5.0, keep_time=False)
    await speaker.start()
    try:
        await speaker.speak(TEXT)
    finally:
        await speaker.stop()
    [record] = player.records
    expected = wav_seconds(await espeak_wav(TEXT, voice="en-us"))
    assert record.duration == pytest.approx(expected, rel=0.1)
    assert record.error is None


async def test_an_unknown_voice_is_an_error_naming_it(babi_tts: Service) -> None:
    speaker = WyomingSpeaker(babi_tts.uri, RecordingPlayer(realtime=False), voice="klingon", timeout_s=5.0)
    await speaker.start()
    try:
        with pytest.raises(SpeechError, match="no espeak-ng voice 'klingon'"):
            await speaker.synthesize(TEXT)
    finally:
        await speaker.stop()


async def test_service_killed_mid_utterance_the_local_voice_speaks(caplog) -> None:
    slow = plain("tts", "--chunk-delay-s", "0.05").start()
    events: list[tuple[str, str]] = []
    player = RecordingPlayer(realtime=False)
    local = NullSpeaker(realtime=False)
    speaker = FallbackSpeaker(
        WyomingSpeaker(slow.uri, player, timeout_s=10.0), local, retry_s=60, on_event=lambda k, t: events.append((k, t))
    )
    try:
        await speaker.start()
        task = asyncio.create_task(speaker.speak("One, two, three, four, five, six, seven, eight, nine, ten."))
        await asyncio.sleep(0.4)  # the audio is still streaming in
        assert not task.done()
        slow.kill()
        with caplog.at_level(logging.WARNING, logger="babi.speech.fallback"):
            await asyncio.wait_for(task, 10)
            await speaker.speak("And again.")  # within retry_s: the local voice at once
    finally:
        await speaker.stop()
        slow.stop()
    assert local.spoken == ["One, two, three, four, five, six, seven, eight, nine, ten.", "And again."]
    assert player.records == []
    assert speaker.failing and speaker.fallbacks == 2
    assert [k for k, _ in events] == ["speaking_started", "speaking_finished"] * 2
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "closed the connection mid-utterance" in warnings[0]


async def test_down_at_start_slow_then_back(caplog) -> None:
    port = free_port()
    player = RecordingPlayer(realtime=False)
    local = NullSpeaker(realtime=False)
    remote = WyomingSpeaker(f"tcp://127.0.0.1:{port}", player, timeout_s=0.5, keep_time=False)
    speaker = FallbackSpeaker(remote, local, retry_s=0.1)
    with caplog.at_level(logging.WARNING, logger="babi.speech.fallback"):
        await speaker.start()  # nothing listens: the local voice is ready anyway
        await speaker.speak("first")
        assert local.spoken == ["first"]
        slow = plain("tts", "--chunk-delay-s", "1.0")
        slow.port = port
        slow.start()
        try:
            await asyncio.sleep(0.2)
            await speaker.speak("second")  # retried, but too slow: the local voice again
            assert local.spoken == ["first", "second"]
            assert "no complete audio within 0.5 s" in speaker.last_error
        finally:
            slow.stop()
        fast = plain("tts")
        fast.port = port
        fast.start()
        try:
            await asyncio.sleep(0.2)
            await speaker.speak("third")
        finally:
            fast.stop()
            await speaker.stop()
    assert local.spoken == ["first", "second"]
    assert len(player.records) == 1 and not speaker.failing
    assert "is back after" in caplog.text


def test_serve_names_a_bad_uri_and_a_taken_port(babi_tts: Service) -> None:
    from tests.conftest import babi

    bad = babi("serve", "tts", "--uri", "http://127.0.0.1:1", timeout=60)
    assert bad.returncode == 1 and "--uri 'http://127.0.0.1:1'" in bad.stderr
    taken = babi("serve", "tts", "--uri", babi_tts.uri, timeout=60)
    assert taken.returncode == 1 and f"cannot listen on {babi_tts.uri}" in taken.stderr
