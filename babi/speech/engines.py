"""Speakers and players by config name, and the "speech off, text only" fallback."""

from __future__ import annotations

import logging
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from babi.errors import ConfigError, SpeechError
from babi.speech.espeak import WavFileSpeaker
from babi.speech.player import AudioPlayer, NullPlayer, RecordingPlayer, SubprocessPlayer
from babi.speech.pyttsx3_speaker import Pyttsx3Speaker
from babi.speech.speaker import NullSpeaker, SpeakerBase, SpeechEventCallback

log = logging.getLogger(__name__)

SPEAKER_ENGINES = ("pyttsx3", "wavfile", "null")
PLAYERS = ("aplay", "record", "null")


@dataclass(slots=True)
class SpeechConfig:
    """The ``[speech]`` table; each field's key is ``speech.<field>``."""

    engine: str = "pyttsx3"
    """``speech.engine``: "pyttsx3", "wavfile" (espeak-ng to WAV files) or "null"."""
    voice: str = ""
    """``speech.voice``: engine voice ("" = the engine's default; espeak-ng: "en", "cmn")."""
    rate_wpm: int = 170
    """``speech.rate_wpm``: speaking rate in words per minute."""
    volume: float = 1.0
    """``speech.volume``: 0.0-1.0 (pyttsx3)."""
    output: str = "auto"
    """``speech.output`` (pyttsx3): "engine" (pyttsx3 plays), "player" (babi's player
    plays pyttsx3's WAV, interruptible), "auto" (player on Linux, engine elsewhere)."""
    player_command: tuple[str, ...] = ("aplay", "-q")
    """``speech.player_command``: how "player" output plays a WAV."""
    wav_dir: str = ""
    """``speech.wav_dir`` (wavfile): where utterances go ("" = a babi-speech temp folder)."""
    realtime: bool = True
    """``speech.realtime`` (wavfile, null): speaking lasts as long as the audio would."""
    driver: str = ""
    """``speech.driver`` (pyttsx3): driver name ("" = the platform's; "dummy" = silent)."""

    def __post_init__(self) -> None:
        if self.rate_wpm <= 0:
            raise ConfigError(f"speech.rate_wpm must be > 0, got {self.rate_wpm!r}")
        if not 0 <= self.volume <= 1:
            raise ConfigError(f"speech.volume must be between 0 and 1, got {self.volume!r}")
        if not self.player_command:
            raise ConfigError("speech.player_command must not be empty")


@dataclass(slots=True)
class AudioConfig:
    """The ``[audio]`` table for motion audio tracks; keys ``audio.<field>``."""

    player: str = "aplay"
    """``audio.player``: "aplay" (a command line), "record" (headless, keeps timing) or "null"."""
    command: tuple[str, ...] = ("aplay", "-q")
    """``audio.command``: the command line for "aplay"; the file path is appended."""

    def __post_init__(self) -> None:
        if not self.command:
            raise ConfigError("audio.command must not be empty")


def create_player(config: AudioConfig | None = None) -> AudioPlayer:
    config = config or AudioConfig()
    if config.player == "aplay":
        return SubprocessPlayer(config.command)
    if config.player == "record":
        return RecordingPlayer()
    if config.player == "null":
        return NullPlayer()
    raise ConfigError(f"audio.player {config.player!r} is not one of {', '.join(PLAYERS)}")


def create_speaker(config: SpeechConfig | None = None, *, on_event: SpeechEventCallback | None = None) -> SpeakerBase:
    """Build (not start) the configured speaker."""
    config = config or SpeechConfig()
    if config.engine == "pyttsx3":
        output = config.output
        if output == "auto":
            output = "player" if sys.platform.startswith("linux") else "engine"
        if output not in ("engine", "player"):
            raise ConfigError(f"speech.output {config.output!r} is not one of auto, engine, player")
        return Pyttsx3Speaker(
            driver=config.driver or None,
            voice=config.voice or None,
            rate_wpm=config.rate_wpm,
            volume=config.volume,
            on_event=on_event,
            player=SubprocessPlayer(config.player_command) if output == "player" else None,
        )
    if config.engine == "wavfile":
        directory = Path(config.wav_dir) if config.wav_dir else Path(tempfile.gettempdir()) / "babi-speech"
        return WavFileSpeaker(
            directory, voice=config.voice or "en", rate_wpm=config.rate_wpm, realtime=config.realtime, on_event=on_event
        )
    if config.engine == "null":
        return NullSpeaker(realtime=config.realtime, wpm=config.rate_wpm, on_event=on_event)
    raise ConfigError(f"speech.engine {config.engine!r} is not one of {', '.join(SPEAKER_ENGINES)}")


async def start_speaker(speaker: SpeakerBase) -> SpeakerBase:
    """Start `speaker`; if its engine cannot run, log why and return a started silent
    `NullSpeaker` (same callback, same timing) instead: speech off, text only."""
    try:
        await speaker.start()
        return speaker
    except SpeechError as exc:
        log.warning("speech off, text only: %s", exc)
        fallback = NullSpeaker(realtime=True, on_event=speaker.on_event)
        await fallback.start()
        return fallback
