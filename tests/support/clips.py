"""Speech clips made with espeak-ng, with known speech bounds, for tests, benchmarks and demos.

Because the clip is built here, where speech starts and ends is known to the sample,
which is what end-of-speech latency is measured from.
"""

from __future__ import annotations

import io
import shutil
import subprocess
import wave
from dataclasses import dataclass

import numpy as np
import soxr

from babi.errors import AudioError
from babi.voice.capture.source import SAMPLE_RATE, float_to_pcm16, to_float_mono

_ACTIVE_DBFS = -45.0


@dataclass(frozen=True, slots=True)
class Clip:
    """16 kHz mono int16 audio with speech in [speech_start, speech_end] seconds."""

    pcm: bytes
    text: str
    speech_start: float
    speech_end: float
    voice: str = ""
    rate: int = 0
    snr_db: float | None = None

    @property
    def duration(self) -> float:
        return len(self.pcm) / (2 * SAMPLE_RATE)

    def samples(self) -> np.ndarray:
        return np.frombuffer(self.pcm, dtype="<i2").astype(np.float32) / 32768.0


def espeak_available() -> bool:
    return shutil.which("espeak-ng") is not None


def espeak(text: str, voice: str = "en-us", rate: int = 160) -> np.ndarray:
    """`text` spoken by espeak-ng, as float32 mono at 16 kHz."""
    if not espeak_available():
        raise AudioError("espeak-ng is not installed (Debian/Ubuntu: apt install espeak-ng)")
    proc = subprocess.run(
        ["espeak-ng", "-v", voice, "-s", str(rate), "--stdout", text], capture_output=True, check=False
    )
    if proc.returncode != 0 or not proc.stdout:
        raise AudioError(f"espeak-ng failed for voice {voice!r}: {proc.stderr.decode(errors='replace').strip()}")
    with wave.open(io.BytesIO(proc.stdout)) as w:
        rate_in, channels = w.getframerate(), w.getnchannels()
        raw = w.readframes(w.getnframes())
    x = to_float_mono(np.frombuffer(raw, dtype="<i2"), channels)
    return soxr.resample(x, rate_in, SAMPLE_RATE).astype(np.float32)


def active_bounds(x: np.ndarray, dbfs: float = _ACTIVE_DBFS) -> tuple[int, int]:
    """First and one-past-last sample louder than `dbfs` (speech bounds of a clean signal)."""
    loud = np.flatnonzero(np.abs(x) > 10 ** (dbfs / 20))
    if len(loud) == 0:
        return 0, 0
    return int(loud[0]), int(loud[-1]) + 1


def noise(n: int, rng: np.random.Generator, rms: float) -> np.ndarray:
    return (rng.standard_normal(n) * rms).astype(np.float32)


def make_clip(
    text: str,
    *,
    voice: str = "en-us",
    rate: int = 160,
    lead_s: float = 0.5,
    tail_s: float = 1.0,
    snr_db: float | None = None,
    seed: int = 0,
) -> Clip:
    """Speech between `lead_s` and `tail_s` of silence, white noise at `snr_db` if given."""
    speech = espeak(text, voice, rate)
    start, end = active_bounds(speech)
    if end <= start:
        raise AudioError(f"espeak-ng produced no audible speech for {text!r}")
    speech = speech[start:end]
    lead, tail = int(lead_s * SAMPLE_RATE), int(tail_s * SAMPLE_RATE)
    x = np.concatenate([np.zeros(lead, np.float32), speech, np.zeros(tail, np.float32)])
    if snr_db is not None:
        speech_rms = float(np.sqrt(np.mean(speech**2)))
        x = x + noise(len(x), np.random.default_rng(seed), speech_rms / 10 ** (snr_db / 20))
    return Clip(
        pcm=float_to_pcm16(x),
        text=text,
        speech_start=lead / SAMPLE_RATE,
        speech_end=(lead + len(speech)) / SAMPLE_RATE,
        voice=voice,
        rate=rate,
        snr_db=snr_db,
    )


def silence(seconds: float, *, noise_dbfs: float | None = None, seed: int = 0) -> bytes:
    """Digital silence, or white noise at `noise_dbfs` RMS."""
    n = int(seconds * SAMPLE_RATE)
    if noise_dbfs is None:
        return bytes(2 * n)
    return float_to_pcm16(noise(n, np.random.default_rng(seed), 10 ** (noise_dbfs / 20)))
