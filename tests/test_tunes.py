"""The committed tunes exist, fit their motions and are what the generator produces."""

from __future__ import annotations

import tomllib
import wave
from pathlib import Path

import numpy as np
import pytest

from babi import tunes

LIBRARY = Path(tunes.__file__).parent / "motions" / "library.toml"


def _motion_seconds(name: str) -> float:
    motion = tomllib.loads(LIBRARY.read_text())["motions"][name]
    return max(sum(s["ms"] for s in t["steps"]) for t in motion["tracks"] if "steps" in t) / 1000


def _read(path: Path) -> tuple[wave._wave_params, np.ndarray]:
    with wave.open(str(path), "rb") as w:
        return w.getparams(), np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")


@pytest.mark.parametrize("name", ["dance", "sing"])
def test_committed_file_matches_motion_and_generator(name):
    path = tunes.AUDIO_DIR / f"{name}.wav"
    assert path.stat().st_size < 400_000
    params, samples = _read(path)
    assert (params.nchannels, params.sampwidth, params.framerate) == (1, 2, 22050)
    assert params.nframes / params.framerate == pytest.approx(_motion_seconds(name), abs=1e-3)
    generated = tunes.render(tunes.TUNES[name])
    assert generated.shape == samples.shape
    # Equal up to one LSB: numpy's sin may differ in the last bit across CPUs/versions.
    assert np.max(np.abs(generated.astype(int) - samples.astype(int))) <= 1
    assert np.mean(generated == samples) > 0.999


@pytest.mark.parametrize("name", ["dance", "sing"])
def test_tune_is_music_not_silence_or_clipping(name):
    samples = tunes.render(tunes.TUNES[name]).astype(float) / 32768
    assert 0.79 < np.max(np.abs(samples)) < 0.81
    assert abs(samples[-1]) < 0.01, "ends faded out, no click"
    # Each half second carries sound (no dropouts), and the pitch content changes over time.
    chunks = samples[: len(samples) // 11025 * 11025].reshape(-1, 11025)
    assert np.all(np.sqrt(np.mean(chunks**2, axis=1)) > 0.02)
    peaks = {int(np.argmax(np.abs(np.fft.rfft(c * np.hanning(len(c)))))) for c in chunks}
    assert len(peaks) >= 3


def test_entry_point_writes_deterministic_files(tmp_path, capsys):
    assert tunes.main(["--out", str(tmp_path)]) == 0
    first = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(first) == {"dance.wav", "sing.wav"}
    tunes.main(["--out", str(tmp_path), "sing"])
    assert (tmp_path / "sing.wav").read_bytes() == first["sing.wav"]
    assert "sing.wav: 6.4 s" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        tunes.main(["--out", str(tmp_path), "polka"])
