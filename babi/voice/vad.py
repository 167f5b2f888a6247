"""Voice activity: per-frame speech detection (webrtcvad) and utterance segmentation.

The segmenter is pure and clock-free: it is fed (frame duration, is_speech, payload)
and answers with Start/Speech/End decisions, so its timing rules are tested with
synthetic durations and behave the same on a live microphone and a file read at full
speed. Following thesis 4.2(3), an utterance ends when non-speech lasts longer than a
threshold.

Default choices (peers in FIELD-NOTES: Home Assistant ends after 0.7 s of silence,
wire-pod after 230 ms once 180 ms of speech were heard):

- ``end_silence_ms = 500``: long enough not to cut a chat sentence at a comma, short
  enough that chat feels prompt. Commands do not wait for it: the recognizer's early
  commit (`babi.voice.asr.AsrConfig`: a command partial after 120 ms of silence) is what
  meets the 300 ms end-of-speech -> first-code target.
- ``speech_start_ms = 90`` (three 30 ms frames): webrtcvad calls the first two or three
  frames of a noisy stream speech while it adapts, and a stray voiced frame should not
  open an utterance; a short "sing" still does.
- ``pre_roll_ms = 300``: the audio before the detected onset is kept, so the first
  phoneme (often weak: the /s/ of "sing", the /k/ of "close") reaches the recognizer.
- ``min_speech_ms = 150`` (wire-pod: 180 ms): clicks and coughs are dropped; the
  shortest command ("sing" at a fast rate) is about 300 ms.
- ``max_utterance_ms = 10000``: a monologue is cut and recognized in pieces
  (Home Assistant times out at 15 s).
- ``aggressiveness = 3`` (wire-pod's choice), ``frame_ms = 30``: measured here on white
  noise at -40 dBFS, mode 2 calls 69 % of frames speech, mode 3 none, while both find
  the same frames in clean speech; and mode 2 hangs on in 10 dB SNR noise after speech.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import StrEnum
from typing import Generic, TypeVar

from babi.config import VadConfig
from babi.voice.capture.source import SAMPLE_RATE, frame_bytes

T = TypeVar("T")


class EndReason(StrEnum):
    SILENCE = "silence"
    MAX_LENGTH = "max_length"
    FLUSH = "flush"
    """The input ended mid-utterance."""
    COMMAND_SILENCE = "command_silence"
    """Ended by the front end: a command phrase was heard and a shorter silence followed."""
    COMMAND_STABLE = "command_stable"
    """Ended by the front end: the grammar partial stayed one command sentence long enough."""


@dataclass(frozen=True, slots=True)
class Start(Generic[T]):
    frames: tuple[T, ...]
    """Pre-roll plus the onset frames, oldest first."""
    pre_roll_ms: float


@dataclass(frozen=True, slots=True)
class Speech(Generic[T]):
    frame: T


@dataclass(frozen=True, slots=True)
class End:
    reason: EndReason
    duration_ms: float
    """From onset to this frame, without the pre-roll."""
    voiced_ms: float
    trailing_silence_ms: float
    accepted: bool
    """False when there was less voiced audio than ``min_speech_ms``."""


Decision = Start[T] | Speech[T] | End


class Segmenter(Generic[T]):
    """Turns a stream of (duration, is_speech) frames into utterances."""

    def __init__(self, config: VadConfig | None = None) -> None:
        self.config = config or VadConfig()
        self._history: deque[tuple[float, bool, T]] = deque()
        self._history_ms = 0.0
        self._onset_ms = 0.0
        self.in_utterance = False
        self.duration_ms = 0.0
        self.voiced_ms = 0.0
        self.trailing_silence_ms = 0.0

    def feed(self, duration_ms: float, is_speech: bool, payload: T) -> list[Decision[T]]:
        if duration_ms <= 0:
            raise ValueError(f"frame duration must be positive, got {duration_ms}")
        if self.in_utterance:
            return self._in_speech(duration_ms, is_speech, payload)
        return self._in_silence(duration_ms, is_speech, payload)

    def flush(self) -> list[Decision[T]]:
        """End an open utterance because the input ended."""
        if not self.in_utterance:
            self._reset()
            return []
        return [self._end(EndReason.FLUSH)]

    def end_now(self, reason: EndReason) -> End:
        """End the open utterance here (the front end knows more than the VAD does)."""
        if not self.in_utterance:
            raise ValueError("no utterance to end")
        return self._end(reason)

    def _in_silence(self, duration_ms: float, is_speech: bool, payload: T) -> list[Decision[T]]:
        cfg = self.config
        self._history.append((duration_ms, is_speech, payload))
        self._history_ms += duration_ms
        self._onset_ms = self._onset_ms + duration_ms if is_speech else 0.0
        keep = cfg.pre_roll_ms + self._onset_ms
        while self._history and self._history_ms - self._history[0][0] >= keep:
            self._history_ms -= self._history.popleft()[0]
        if not is_speech or self._onset_ms < max(cfg.speech_start_ms, duration_ms):
            return []
        frames = tuple(p for _, _, p in self._history)
        pre_roll = self._history_ms - self._onset_ms
        self.in_utterance = True
        self.duration_ms = self._onset_ms
        self.voiced_ms = self._onset_ms
        self.trailing_silence_ms = 0.0
        self._history.clear()
        self._history_ms = 0.0
        self._onset_ms = 0.0
        return [Start(frames, pre_roll)]

    def _in_speech(self, duration_ms: float, is_speech: bool, payload: T) -> list[Decision[T]]:
        cfg = self.config
        self.duration_ms += duration_ms
        if is_speech:
            self.voiced_ms += duration_ms
            self.trailing_silence_ms = 0.0
        else:
            self.trailing_silence_ms += duration_ms
        out: list[Decision[T]] = [Speech(payload)]
        if self.trailing_silence_ms >= cfg.end_silence_ms:
            out.append(self._end(EndReason.SILENCE))
        elif self.duration_ms >= cfg.max_utterance_ms:
            out.append(self._end(EndReason.MAX_LENGTH))
        return out

    def _end(self, reason: EndReason) -> End:
        end = End(
            reason=reason,
            duration_ms=self.duration_ms,
            voiced_ms=self.voiced_ms,
            trailing_silence_ms=self.trailing_silence_ms,
            accepted=self.voiced_ms >= self.config.min_speech_ms,
        )
        self._reset()
        return end

    def _reset(self) -> None:
        self.in_utterance = False
        self.duration_ms = self.voiced_ms = self.trailing_silence_ms = 0.0
        self._history.clear()
        self._history_ms = 0.0
        self._onset_ms = 0.0


class SpeechDetector:
    """webrtcvad's per-frame speech/non-speech call on 16 kHz int16 frames."""

    def __init__(self, aggressiveness: int = 3, frame_ms: int = 30) -> None:
        import webrtcvad

        self._vad = webrtcvad.Vad(aggressiveness)
        self.frame_ms = frame_ms
        self._size = frame_bytes(frame_ms)

    def is_speech(self, frame: bytes) -> bool:
        if len(frame) != self._size:
            raise ValueError(f"VAD frames must be {self._size} bytes ({self.frame_ms} ms), got {len(frame)}")
        return bool(self._vad.is_speech(frame, SAMPLE_RATE))
