"""Audio sources: where the 16 kHz mono int16 frames the voice front end hears come from.

Every source is an `AudioSource`: entered with ``async with``, then iterated for
`AudioFrame` objects of exactly ``frame_ms`` of audio each (the last one zero-padded).
"""

from babi.voice.capture.microphone import MicrophoneSource
from babi.voice.capture.pcm import PcmBufferSource, RawPcmSource
from babi.voice.capture.source import (
    SAMPLE_RATE,
    SAMPLE_WIDTH,
    AudioFrame,
    AudioSource,
    Framer,
    Pacer,
    frame_bytes,
)
from babi.voice.capture.wav import WavFileSource, read_wav_16k

__all__ = [
    "SAMPLE_RATE",
    "SAMPLE_WIDTH",
    "AudioFrame",
    "AudioSource",
    "Framer",
    "MicrophoneSource",
    "Pacer",
    "PcmBufferSource",
    "RawPcmSource",
    "WavFileSource",
    "frame_bytes",
    "read_wav_16k",
]
