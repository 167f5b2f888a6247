"""Noise suppression and automatic gain before the VAD and the recognizer.

WebRTC's audio processing (through the ``webrtc-noise-gain`` package, as Home
Assistant's Wyoming satellite uses it): a high-pass filter, then noise suppression
(levels 1..4, stronger each) and automatic gain towards ``auto_gain_dbfs`` below full
scale. The VAD and vosk both see the cleaned audio; on white noise at 10 dB SNR level 4
took command accuracy from 80 % to 97.8 % (docs/voice.md).

WebRTC works on 10 ms chunks and keeps state across them (its noise estimate, the
gain), so one `AudioCleaner` serves one stream, frame after frame, in order.
"""

from __future__ import annotations

from typing import Any

from babi.config import CleanupConfig
from babi.errors import AudioError
from babi.voice.capture.source import SAMPLE_RATE, SAMPLE_WIDTH, AudioFrame

CHUNK_BYTES = SAMPLE_RATE // 100 * SAMPLE_WIDTH
"""What WebRTC processes at a time: 10 ms."""


class AudioCleaner:
    """One stream's WebRTC processor: frames in, cleaned frames of the same size out."""

    def __init__(self, config: CleanupConfig) -> None:
        try:
            from webrtc_noise_gain import AudioProcessor
        except ImportError as exc:
            raise AudioError(
                "voice.noise_suppression / voice.auto_gain_dbfs need the webrtc-noise-gain package "
                "(pip install webrtc-noise-gain), or set both to 0"
            ) from exc
        self.config = config
        self._processor: Any = AudioProcessor(config.auto_gain_dbfs, config.noise_suppression)

    def process(self, pcm: bytes) -> bytes:
        """Clean a whole number of 10 ms chunks (every frame size the VAD takes is one)."""
        if len(pcm) % CHUNK_BYTES:
            raise AudioError(f"cleanup needs whole 10 ms chunks ({CHUNK_BYTES} bytes), got {len(pcm)} bytes")
        process = self._processor.Process10ms
        return b"".join(process(pcm[i : i + CHUNK_BYTES]).audio for i in range(0, len(pcm), CHUNK_BYTES))

    def frame(self, frame: AudioFrame) -> AudioFrame:
        return AudioFrame(self.process(frame.pcm), frame.pos, frame.t)
