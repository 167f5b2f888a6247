"""Wyoming servers built only from the `wyoming` package's own classes, as a third party
writes them (like wyoming-vosk or wyoming-piper): no babi code on the server side.

    python -m tests.wyoming.plain_servers asr --uri tcp://127.0.0.1:PORT [--delay-s S]
    python -m tests.wyoming.plain_servers tts --uri tcp://127.0.0.1:PORT [--chunk-delay-s S]

The ASR server is non-streaming: it decodes with vosk's full vocabulary and answers one
``transcript`` after ``audio-stop`` (after ``--delay-s``: a slow server). The TTS server
runs espeak-ng and sends its audio in 1024-sample chunks (``--chunk-delay-s`` between them:
a slow one, to be killed mid-utterance).
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import subprocess
import wave
from functools import partial

from wyoming.asr import Transcribe, Transcript
from wyoming.audio import AudioChunk, AudioChunkConverter, AudioStart, AudioStop
from wyoming.event import Event
from wyoming.info import AsrModel, AsrProgram, Attribution, Describe, Info, TtsProgram, TtsVoice
from wyoming.server import AsyncEventHandler, AsyncServer
from wyoming.tts import Synthesize

ATTRIBUTION = Attribution(name="tests", url="")


class PlainAsr(AsyncEventHandler):
    def __init__(self, reader, writer, *, model, delay_s: float) -> None:
        super().__init__(reader, writer)
        self.model = model
        self.delay_s = delay_s
        self.converter = AudioChunkConverter(rate=16000, width=2, channels=1)
        self.rec = None

    async def handle_event(self, event: Event) -> bool:
        import vosk

        if Describe.is_type(event.type):
            model = AsrModel(
                name="vosk-small-en",
                description="",
                attribution=ATTRIBUTION,
                installed=True,
                version=None,
                languages=["en"],
            )
            program = AsrProgram(
                name="plain-vosk", description="", attribution=ATTRIBUTION, installed=True, version="1", models=[model]
            )
            await self.write_event(Info(asr=[program]).event())
        elif Transcribe.is_type(event.type):
            pass
        elif AudioStart.is_type(event.type):
            self.rec = vosk.KaldiRecognizer(self.model, 16000.0)
        elif AudioChunk.is_type(event.type):
            self.rec.AcceptWaveform(self.converter.convert(AudioChunk.from_event(event)).audio)
        elif AudioStop.is_type(event.type):
            text = json.loads(self.rec.FinalResult()).get("text", "")
            await asyncio.sleep(self.delay_s)
            await self.write_event(Transcript(text=text).event())
            return False
        return True


class PlainTts(AsyncEventHandler):
    def __init__(self, reader, writer, *, chunk_delay_s: float) -> None:
        super().__init__(reader, writer)
        self.chunk_delay_s = chunk_delay_s

    async def handle_event(self, event: Event) -> bool:
        if Describe.is_type(event.type):
            voice = TtsVoice(
                name="en-us", description="", attribution=ATTRIBUTION, installed=True, version=None, languages=["en"]
            )
            program = TtsProgram(
                name="plain-espeak",
                description="",
                attribution=ATTRIBUTION,
                installed=True,
                version="1",
                voices=[voice],
            )
            await self.write_event(Info(tts=[program]).event())
            return True
        if not Synthesize.is_type(event.type):
            return True
        text = Synthesize.from_event(event).text
        wav = subprocess.run(["espeak-ng", "--stdout", "-v", "en-us", text], capture_output=True, check=True).stdout
        with wave.open(io.BytesIO(wav)) as w:
            rate, width, channels = w.getframerate(), w.getsampwidth(), w.getnchannels()
            pcm = w.readframes(w.getnframes())
        await self.write_event(AudioStart(rate=rate, width=width, channels=channels).event())
        step = 1024 * width * channels
        for i in range(0, len(pcm), step):
            await self.write_event(
                AudioChunk(rate=rate, width=width, channels=channels, audio=pcm[i : i + step]).event()
            )
            if self.chunk_delay_s:
                await asyncio.sleep(self.chunk_delay_s)
        await self.write_event(AudioStop().event())
        return False


async def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("service", choices=["asr", "tts"])
    parser.add_argument("--uri", required=True)
    parser.add_argument("--delay-s", type=float, default=0.0)
    parser.add_argument("--chunk-delay-s", type=float, default=0.0)
    args = parser.parse_args()
    if args.service == "asr":
        import vosk

        from babi.voice.model import resolve_model_path  # only to find the installed model folder

        vosk.SetLogLevel(-1)
        model = vosk.Model(str(resolve_model_path(None, "en")))
        factory = partial(PlainAsr, model=model, delay_s=args.delay_s)
    else:
        factory = partial(PlainTts, chunk_delay_s=args.chunk_delay_s)
    server = AsyncServer.from_uri(args.uri)
    await server.start(factory)
    print("ready", flush=True)
    await asyncio.Event().wait()


if __name__ == "__main__":
    asyncio.run(main())
