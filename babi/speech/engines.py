"""Speakers and players by config name, and the "speech off, text only" fallback."""

from __future__ import annotations

import logging
import sys
import tempfile
from pathlib import Path

from babi.config import PLAYERS, SPEAKER_ENGINES, AudioConfig, SpeechConfig
from babi.errors import ConfigError, SpeechError
from babi.speech.espeak import WavFileSpeaker
from babi.speech.player import AudioPlayer, NullPlayer, RecordingPlayer, SubprocessPlayer
from babi.speech.pyttsx3_speaker import Pyttsx3Speaker
from babi.speech.speaker import NullSpeaker, SpeakerBase, SpeechEventCallback

log = logging.getLogger(__name__)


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
    """Build (not start) the configured speaker, with its voice per language."""
    config = config or SpeechConfig()
    speaker = _create_speaker(config, on_event)
    speaker.voices = dict(config.voices)
    return speaker


def _create_speaker(config: SpeechConfig, on_event: SpeechEventCallback | None) -> SpeakerBase:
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
            player=(
                SubprocessPlayer(config.player_command, part="speech", setting="speech.player_command")
                if output == "player"
                else None
            ),
        )
    if config.engine == "wavfile":
        directory = Path(config.wav_dir) if config.wav_dir else Path(tempfile.gettempdir()) / "babi-speech"
        return WavFileSpeaker(
            directory, voice=config.voice or "en", rate_wpm=config.rate_wpm, realtime=config.realtime, on_event=on_event
        )
    if config.engine == "null":
        return NullSpeaker(realtime=config.realtime, wpm=config.rate_wpm, on_event=on_event)
    if config.engine == "wyoming":
        from babi.speech.fallback import FallbackSpeaker
        from babi.wyoming.tts_client import WyomingSpeaker

        remote = WyomingSpeaker(
            config.uri, SubprocessPlayer(config.player_command), voice=config.voice or None, timeout_s=config.timeout_s
        )
        remote.voices = dict(config.voices)
        local = create_speaker(config.model_copy(update={"engine": config.fallback}))
        return FallbackSpeaker(remote, local, retry_s=config.retry_s, on_event=on_event)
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
