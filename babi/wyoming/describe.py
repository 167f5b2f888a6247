"""What babi's Wyoming servers say about themselves when asked to ``describe``.

Home Assistant's Wyoming integration lists the programs, models and voices from this
answer and picks a language from ``languages``; the attribution names who made the model
or voice, as Wyoming servers do.
"""

from __future__ import annotations

import asyncio
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from wyoming.info import AsrModel, AsrProgram, Attribution, Info, TtsProgram, TtsVoice

from babi import __version__

ASR_PROGRAM = "babi-vosk"
"""babi's recognizer answers every audio chunk with one transcript chunk; its client
counts on that when it sees this name (`babi.wyoming.asr_client`)."""
TTS_PROGRAM = "babi-espeak"

# babi's own events between its client and its server, beside Wyoming's (other clients
# and servers never send them, and Wyoming peers skip event types they do not know).
CLEANED_AUDIO = "babi-audio-cleaned"
"""The next ``audio-chunk`` as the client's noise suppression cleaned it (the free and
the second grammar recognizer hear that one), payload only."""
READINGS = "babi-readings"
"""Sent on ``audio-stop`` before the free recognizer is finished: the grammar views' n
best readings, ``{"readings": [[text, score], ...], "cleaned": [...]}``, so the client
decides a command as the local recognizer does, without waiting for the free text."""

BABI = Attribution(name="babi", url="")
"""babi has no public home page yet; an empty url is what Wyoming allows for that."""
VOSK = Attribution(name="Alpha Cephei (vosk)", url="https://alphacephei.com/vosk/models")
ESPEAK = Attribution(name="eSpeak NG", url="https://github.com/espeak-ng/espeak-ng")


def asr_info(model_path: Path, language: str) -> Info:
    model = AsrModel(
        name=model_path.name,
        description=f"vosk {model_path.name}: babi's command grammar and free text",
        attribution=VOSK,
        installed=True,
        version=None,
        languages=[language],
    )
    program = AsrProgram(
        name=ASR_PROGRAM,
        description="babi's streaming vosk recognizer (command grammar + free text)",
        attribution=BABI,
        installed=True,
        version=__version__,
        models=[model],
        supports_transcript_streaming=True,
    )
    return Info(asr=[program])


@dataclass(frozen=True, slots=True)
class EspeakVoice:
    name: str
    """What espeak-ng's ``-v`` takes (``en-us``, ``cmn``)."""
    language: str
    description: str


def _parse_voices(listing: str) -> list[EspeakVoice]:
    voices = []
    for line in listing.splitlines()[1:]:
        parts = line.split()
        if len(parts) >= 4 and re.fullmatch(r"\d+", parts[0]):
            voices.append(EspeakVoice(name=parts[1], language=parts[1], description=parts[3].replace("_", " ")))
    return voices


async def espeak_voices(executable: str = "espeak-ng") -> list[EspeakVoice]:
    """espeak-ng's installed voices (``espeak-ng --voices``); [] if it is not installed."""
    exe = shutil.which(executable)
    if exe is None:
        return []
    proc = await asyncio.create_subprocess_exec(
        exe, "--voices", stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL
    )
    out, _ = await proc.communicate()
    return _parse_voices(out.decode(errors="replace"))


def tts_info(voices: list[EspeakVoice]) -> Info:
    program = TtsProgram(
        name=TTS_PROGRAM,
        description="babi's voice: espeak-ng, as babi's speech engines use it",
        attribution=BABI,
        installed=True,
        version=__version__,
        voices=[
            TtsVoice(
                name=v.name,
                description=v.description,
                attribution=ESPEAK,
                installed=True,
                version=None,
                languages=[v.language],
            )
            for v in voices
        ],
        supports_synthesize_streaming=False,
    )
    return Info(tts=[program])
