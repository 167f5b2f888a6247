"""babi's Wyoming ASR client against real servers: `babi serve asr`, and a server built
only from the wyoming package's classes; each killed mid-utterance -> the local answers."""

from __future__ import annotations

import asyncio
import json
import logging
import subprocess
import sys
import wave
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import pytest
from wyoming.info import Info

from babi.errors import ServiceError
from babi.intents import command_phrases
from babi.voice.asr import AsrConfig, AsrMode, Recognizer
from babi.voice.capture import PcmBufferSource
from babi.voice.capture.source import AudioFrame
from babi.voice.fallback import FallbackRecognizer
from babi.voice.frontend import Heard, VoiceFrontEnd
from babi.wyoming.asr_client import WyomingRecognizer, describe
from tests.support.clips import silence
from tests.voice.support import Collector, clip, needs_espeak, word_overlap

from .services import Service

pytestmark = needs_espeak

PHRASES = list(command_phrases())


class KillingSource(PcmBufferSource):
    """A buffer source that calls `at(pos)` for each frame: the test's hand on the server."""

    def __init__(self, pcm: bytes, at: Callable[[float], None], **kwargs) -> None:
        super().__init__(pcm, **kwargs)
        self._at = at

    async def __aiter__(self) -> AsyncIterator[AudioFrame]:  # type: ignore[override]
        async for frame in super().__aiter__():
            self._at(frame.pos)
            yield frame


async def hear(source, recognizer, model_path: Path) -> list[Heard]:
    got = Collector()
    front = VoiceFrontEnd(
        source, None, AsrConfig(model_path=model_path), commands=PHRASES, on_heard=got, recognizer=recognizer
    )
    async with recognizer:
        await front.run()
    return got.heard


async def test_describe_babi_serve_asr(babi_asr: Service) -> None:
    info: Info = await describe(babi_asr.uri, 5.0)
    [program] = info.asr
    assert program.name == "babi-vosk" and program.installed and program.supports_transcript_streaming
    [model] = program.models
    assert model.name.startswith("vosk-model") and model.languages == ["en"] and model.installed
    assert model.attribution.name and program.version
    assert not info.tts and not info.wake


async def test_commands_and_chat_through_babi_serve_asr(babi_asr: Service, model_path: Path) -> None:
    pcm = clip("open").pcm + clip("turn around", voice="en-gb").pcm + clip("what is the weather like today").pcm
    remote = WyomingRecognizer(babi_asr.uri, PHRASES, timeout_s=3.0)
    heard = await hear(PcmBufferSource(pcm, frame_ms=30), remote, model_path)
    assert [h.text for h in heard[:2]] == ["open", "turn around"]
    assert heard[0].early_commit, "the server's streamed partials drive the early commit"
    assert remote.lockstep and remote.program == "babi-vosk"
    assert word_overlap("what is the weather like today", heard[2].text) >= 0.6
    assert heard[2].mode is AsrMode.FREE


async def hear_made(pcm: bytes, model_path: Path, make=Recognizer) -> list[Heard]:
    """Through a front end that makes its own recognizer for its grammar, as the daemon's does."""
    got = Collector()
    config = AsrConfig(model_path=model_path)
    front = VoiceFrontEnd(PcmBufferSource(pcm, frame_ms=30), None, config, on_heard=got, make_recognizer=make)
    await front.run()
    return got.heard


async def test_babi_serve_asr_hears_as_the_local_recognizer(babi_asr: Service, model_path: Path) -> None:
    """Same grammar, n best, cleaned audio and decision on both paths: the same utterances
    give the same texts, commands and margins, whether vosk runs here or on the server."""
    pcm = b"".join(
        clip(text, voice=voice, snr_db=snr).pcm
        for text, voice, snr in [
            ("open", "en-us", None),
            ("please dance for me", "en-gb", 20.0),
            ("don't open up", "en-us", None),
            ("turn around", "en+f3", 10.0),
            ("what is the weather like today", "en-us", None),
        ]
    )
    made: list[WyomingRecognizer] = []

    def remote(config: AsrConfig, phrases: list[str], *, alternatives: int = 0, cleaned_grammar: bool = False):
        made.append(
            WyomingRecognizer(
                babi_asr.uri, phrases, alternatives=alternatives, cleaned_grammar=cleaned_grammar, timeout_s=5.0
            )
        )
        return made[-1]

    def seen(heard: list[Heard]) -> list[tuple]:
        return [(h.text, h.mode, h.intent.kind if h.intent else None, h.margin, h.cleaned_margin) for h in heard]

    local = await hear_made(pcm, model_path)
    wyoming = await hear_made(pcm, model_path, remote)
    [recognizer] = made
    assert recognizer.lockstep and recognizer.alternatives > 0 and recognizer.cleaned_grammar
    assert len(recognizer.phrases) > 1000, "the whole grammar travels: command sentences and the sink"
    assert len(local) >= 4 and any(h.mode is AsrMode.GRAMMAR for h in local)
    assert seen(wyoming) == seen(local)


async def test_babi_serve_asr_sends_the_readings_before_the_free_text(babi_asr: Service) -> None:
    """What lets a command fire without waiting for the free recognizer over Wyoming."""
    from wyoming.asr import Transcribe, Transcript
    from wyoming.audio import AudioChunk, AudioStart, AudioStop
    from wyoming.client import AsyncClient

    from babi.wyoming.describe import READINGS

    pcm = clip("open").pcm
    async with AsyncClient.from_uri(babi_asr.uri) as client:
        context = {"babi": {"alternatives": 5, "cleaned_grammar": False}}
        await client.write_event(Transcribe(transcript_terms=PHRASES, context=context).event())
        await client.write_event(AudioStart(rate=16000, width=2, channels=1).event())
        for i in range(0, len(pcm), 960):
            await client.write_event(AudioChunk(rate=16000, width=2, channels=1, audio=pcm[i : i + 960]).event())
        await client.write_event(AudioStop().event())
        types = []
        async with asyncio.timeout(30):
            while not types or types[-1] != "transcript":
                event = await client.read_event()
                assert event is not None
                types.append(event.type)
                if event.type == READINGS:
                    readings = event.data["readings"]
                if Transcript.is_type(event.type):
                    final = Transcript.from_event(event)
    after_audio = [t for t in types if t != "transcript-chunk"]
    assert after_audio.index(READINGS) < after_audio.index("transcript")
    assert readings and readings[0][0] == "open" and len(readings) <= 5
    assert final.text == "open" and final.context["babi"]["free_text"] is not None


async def test_a_plain_wyoming_server_without_streaming(plain_asr: Service, model_path: Path) -> None:
    pcm = clip("turn around").pcm + clip("what is the weather like today").pcm
    remote = WyomingRecognizer(plain_asr.uri, PHRASES, timeout_s=5.0)
    heard = await hear(PcmBufferSource(pcm, frame_ms=30), remote, model_path)
    assert not remote.lockstep
    assert heard[0].text == "turn around" and not heard[0].early_commit
    assert word_overlap("what is the weather like today", heard[1].text) >= 0.6


@pytest.mark.parametrize("server", ["babi", "plain"])
async def test_server_killed_mid_utterance_the_local_recognizer_answers(
    server: str, babi_asr: Service, plain_asr: Service, model_path: Path, caplog
) -> None:
    service = babi_asr if server == "babi" else plain_asr
    first = clip("come here")
    pcm = first.pcm + clip("sing a song").pcm + silence(0.5)
    kill_at = (first.speech_start + first.speech_end) / 2

    def at(pos: float) -> None:
        if pos >= kill_at:
            service.kill()

    local = Recognizer(AsrConfig(model_path=model_path), PHRASES)
    recognizer = FallbackRecognizer(WyomingRecognizer(service.uri, PHRASES, timeout_s=2.0), local, retry_s=60)
    with caplog.at_level(logging.WARNING, logger="babi.voice.fallback"):
        heard = await hear(KillingSource(pcm, at, frame_ms=30), recognizer, model_path)
    assert [h.text for h in heard] == ["come here", "sing a song"]
    assert recognizer.failing and recognizer.fallbacks == 2
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and service.uri in warnings[0].getMessage()


async def test_a_slow_server_times_out_then_a_recovered_one_is_used_again(model_path: Path, caplog) -> None:
    from .services import plain

    slow = plain("asr", "--delay-s", "3").start()
    try:
        local = Recognizer(AsrConfig(model_path=model_path), PHRASES)
        remote = WyomingRecognizer(slow.uri, PHRASES, timeout_s=0.5)
        recognizer = FallbackRecognizer(remote, local, retry_s=0.2)
        with caplog.at_level(logging.WARNING, logger="babi.voice.fallback"):
            heard = await hear(PcmBufferSource(clip("close").pcm, frame_ms=30), recognizer, model_path)
        assert [h.text for h in heard] == ["close"] and recognizer.fallbacks == 1
        assert "no transcript within 0.5 s" in caplog.text
    finally:
        slow.stop()
    fast = plain("asr")
    fast.port = slow.port
    fast.start()
    try:
        await asyncio.sleep(0.3)
        remote.timeout_s = 5.0  # a first decode on a loaded machine may take longer than 0.5 s
        heard = await hear(PcmBufferSource(clip("turn around").pcm, frame_ms=30), recognizer, model_path)
        assert [h.text for h in heard] == ["turn around"]
        assert recognizer.fallbacks == 1
        assert not recognizer.failing, recognizer.last_error
        assert "is back after" in caplog.text
    finally:
        fast.stop()


async def test_unreachable_and_bad_uris_are_service_errors() -> None:
    from tests.mqtt.broker import free_port

    with pytest.raises(ServiceError, match="unreachable"):
        await describe(f"tcp://127.0.0.1:{free_port()}", 1.0)
    with pytest.raises(ServiceError, match="bad Wyoming uri"):
        await describe("http://example.org", 1.0)


async def test_the_server_dying_between_its_readings_and_its_free_text_loses_nothing(model_path: Path, caplog) -> None:
    """babi's own server, in this process, closing the connection right after it sent the
    grammar readings: the local recognizer hears the utterance again and chat gets its text."""
    from functools import partial

    from wyoming.event import Event
    from wyoming.server import AsyncTcpServer

    from babi.wyoming.asr_server import AsrHandler, AsrService
    from babi.wyoming.describe import READINGS, asr_info
    from tests.mqtt.broker import free_port

    class DiesAfterItsReadings(AsrHandler):
        async def write_event(self, event: Event) -> None:
            await super().write_event(event)
            if event.type == READINGS:
                self.writer.transport.abort()
                raise ConnectionResetError("the test pulled the cable after the readings")

    config = AsrConfig(model_path=model_path)
    service = AsrService(config, PHRASES, asr_info(model_path, "en"))
    port = free_port()
    server = AsyncTcpServer("127.0.0.1", port)
    await server.start(partial(DiesAfterItsReadings, service=service))
    try:
        made: list[FallbackRecognizer] = []

        def make(config: AsrConfig, phrases: list[str], *, alternatives: int = 0, cleaned_grammar: bool = False):
            remote = WyomingRecognizer(
                f"tcp://127.0.0.1:{port}", phrases, alternatives=alternatives, cleaned_grammar=cleaned_grammar
            )
            local = Recognizer(config, phrases, alternatives=alternatives, cleaned_grammar=cleaned_grammar)
            made.append(FallbackRecognizer(remote, local, retry_s=60))
            return made[-1]

        with caplog.at_level(logging.WARNING, logger="babi.voice.fallback"):
            heard = await hear_made(clip("what is the weather like today").pcm, model_path, make)
    finally:
        await server.stop()
    [recognizer] = made
    assert service.utterances == 0, "the server never finished the utterance"
    assert len(heard) == 1 and heard[0].mode is AsrMode.FREE
    assert word_overlap("what is the weather like today", heard[0].text) >= 0.6
    assert recognizer.failing and recognizer.fallbacks == 1
    assert "closed the connection" in caplog.text


def test_listen_standalone_uses_the_configured_wyoming_service(babi_asr: Service, tmp_path: Path) -> None:
    """`babi listen --standalone --config` builds the daemon's recognizer too: the service,
    with the local one behind it when the service is gone."""
    config = tmp_path / "babi.toml"
    config.write_text(f'[voice.asr]\nbackend = "wyoming"\nuri = "{babi_asr.uri}"\ntimeout_s = 5.0\n')
    path = tmp_path / "in.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(clip("open").pcm + clip("turn around", voice="en-gb").pcm)

    def listen() -> subprocess.CompletedProcess[str]:
        args = [sys.executable, "-m", "babi", "listen", str(path), "--standalone", "--json", "--config", str(config)]
        return subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)

    served = listen()
    assert served.returncode == 0, served.stderr
    assert [json.loads(line)["command"] for line in served.stdout.splitlines()] == ["open", "rotate"]
    assert "WARNING" not in served.stderr
    babi_asr.kill()
    local = listen()
    assert local.returncode == 0, local.stderr
    assert [json.loads(line)["command"] for line in local.stdout.splitlines()] == ["open", "rotate"]
    assert f"Wyoming service {babi_asr.uri} unreachable" in local.stderr


async def test_babi_serve_asr_pools_recognizers_per_grammar_and_caps_them(model_path: Path) -> None:
    from babi.errors import BabiError
    from babi.wyoming.asr_server import MAX_ACTIVE, AsrService, _Kind
    from babi.wyoming.describe import asr_info

    service = AsrService(AsrConfig(model_path=model_path), PHRASES, asr_info(model_path, "en"))
    kind = _Kind(tuple(PHRASES), 3, False)
    try:
        first = await service.take(kind)
        await service.give_back(kind, first)
        assert await service.take(kind) is first and service.built == 1, "the next utterance reuses it"
        held = [first] + [await service.take(kind) for _ in range(MAX_ACTIVE - 1)]
        with pytest.raises(BabiError, match="busy"):
            await service.take(kind)
        other = _Kind(("open", "close"), 0, False)
        for recognizer in held:
            await service.give_back(kind, recognizer)
        assert service.active == 0
        fresh = await service.take(other)
        assert fresh is not first and service.built == MAX_ACTIVE + 1
        await service.give_back(other, fresh)
    finally:
        await service.close()
