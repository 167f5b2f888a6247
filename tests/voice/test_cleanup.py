"""The WebRTC cleanup stage: it must raise the SNR of noisy speech, keep frames intact,
and refuse settings it cannot take."""

from __future__ import annotations

import numpy as np
import pytest

from babi.config import parse_config
from babi.errors import AudioError, ConfigError
from babi.voice.capture.source import AudioFrame
from babi.voice.cleanup import CHUNK_BYTES, AudioCleaner, CleanupConfig

from .support import clip, needs_espeak


def _snr_db(pcm: bytes, speech_start: float, speech_end: float) -> float:
    """Speech power over noise power, the noise measured 0.5 s after the speech (past
    any release of the suppressor)."""
    x = np.frombuffer(pcm, "<i2").astype(np.float64)
    a, b = int(speech_start * 16000), int(speech_end * 16000)
    noise = float(np.mean(x[b + 8000 :] ** 2))
    speech = float(np.mean(x[a:b] ** 2)) - noise
    return 10 * np.log10(max(speech, 1e-9) / noise)


def _whole_chunks(pcm: bytes) -> bytes:
    return pcm[: len(pcm) // CHUNK_BYTES * CHUNK_BYTES]


@needs_espeak
@pytest.mark.parametrize("level", [1, 2, 4])
def test_noise_suppression_raises_the_snr_of_a_10_db_clip(level: int) -> None:
    noisy = clip("open the door", snr_db=10.0, seed=3)
    pcm = _whole_chunks(noisy.pcm)
    before = _snr_db(pcm, noisy.speech_start, noisy.speech_end)
    after = _snr_db(
        AudioCleaner(CleanupConfig(noise_suppression=level)).process(pcm), noisy.speech_start, noisy.speech_end
    )
    assert 9 < before < 11
    # Measured: about +5 dB at level 1, +10 at 2, +18 at 4.
    assert after > before + 3 * level, (before, after)


@needs_espeak
def test_stronger_suppression_leaves_less_noise() -> None:
    noisy = clip("open", snr_db=10.0, seed=4)
    pcm = _whole_chunks(noisy.pcm)
    snrs = [
        _snr_db(AudioCleaner(CleanupConfig(noise_suppression=level)).process(pcm), noisy.speech_start, noisy.speech_end)
        for level in (1, 2, 3, 4)
    ]
    assert snrs == sorted(snrs), snrs


@needs_espeak
def test_auto_gain_lifts_quiet_speech() -> None:
    quiet = np.frombuffer(_whole_chunks(clip("close").pcm), "<i2") // 20
    pcm = quiet.astype("<i2").tobytes()
    out = np.frombuffer(AudioCleaner(CleanupConfig(noise_suppression=0, auto_gain_dbfs=3)).process(pcm), "<i2").astype(
        np.float64
    )
    assert np.sqrt(np.mean(out**2)) > 2 * np.sqrt(np.mean(quiet.astype(np.float64) ** 2))


def test_frames_keep_their_size_position_and_time() -> None:
    cleaner = AudioCleaner(CleanupConfig(noise_suppression=2))
    rng = np.random.default_rng(0)
    for i, ms in enumerate((10, 20, 30)):
        pcm = (rng.standard_normal(16 * ms) * 1000).astype("<i2").tobytes()
        out = cleaner.frame(AudioFrame(pcm, pos=0.03 * i, t=5.0 + i))
        assert (len(out.pcm), out.pos, out.t) == (len(pcm), 0.03 * i, 5.0 + i)


def test_partial_chunks_are_refused() -> None:
    with pytest.raises(AudioError, match="whole 10 ms chunks"):
        AudioCleaner(CleanupConfig(noise_suppression=1)).process(bytes(CHUNK_BYTES + 2))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"noise_suppression": 5}, "voice.noise_suppression: must be 0..4"),
        ({"noise_suppression": -1}, "voice.noise_suppression: must be 0..4"),
        ({"auto_gain_dbfs": 32}, "voice.auto_gain_dbfs: must be 0..31"),
    ],
)
def test_out_of_range_settings_are_refused(kwargs: dict[str, int], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        CleanupConfig(**kwargs)


def test_settings_come_from_the_voice_table_and_errors_name_the_line() -> None:
    voice = parse_config("[voice]\nnoise_suppression = 3\nauto_gain_dbfs = 0\n").voice
    assert voice.cleanup == CleanupConfig(noise_suppression=3, auto_gain_dbfs=0) and voice.cleanup.enabled
    assert not CleanupConfig(noise_suppression=0, auto_gain_dbfs=0).enabled
    with pytest.raises(ConfigError, match=r"^babi\.toml:3: voice\.auto_gain_dbfs: must be 0\.\.31"):
        parse_config("[voice]\n\nauto_gain_dbfs = 40\n", source="babi.toml")
