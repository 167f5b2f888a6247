"""Speech out and motion audio: `Speaker` engines and `AudioPlayer` implementations.

``create_speaker(SpeechConfig(...))`` and ``create_player(...)`` build them from config;
``start_speaker`` starts one and, if its engine cannot run, falls back to a silent
`NullSpeaker` with a WARNING ("speech off, text only") so the robot keeps working.
"""

from babi.config import AudioConfig, SpeechConfig
from babi.speech.engines import create_player, create_speaker, start_speaker
from babi.speech.espeak import Utterance, WavFileSpeaker, espeak_wav
from babi.speech.player import AudioPlayer, NullPlayer, PlayRecord, RecordingPlayer, SubprocessPlayer, wav_duration
from babi.speech.pyttsx3_speaker import Pyttsx3Speaker
from babi.speech.speaker import (
    NullSpeaker,
    Speaker,
    SpeakerBase,
    SpeechEventCallback,
    SpeechEventKind,
    estimate_duration,
)

__all__ = [
    "AudioConfig",
    "AudioPlayer",
    "NullPlayer",
    "NullSpeaker",
    "PlayRecord",
    "Pyttsx3Speaker",
    "RecordingPlayer",
    "Speaker",
    "SpeakerBase",
    "SpeechConfig",
    "SpeechEventCallback",
    "SpeechEventKind",
    "SubprocessPlayer",
    "Utterance",
    "WavFileSpeaker",
    "create_player",
    "create_speaker",
    "espeak_wav",
    "estimate_duration",
    "start_speaker",
    "wav_duration",
]
