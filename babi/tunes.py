"""BaBi's two original tunes, synthesized with numpy so the repo carries no foreign audio.

The dance and sing motions (thesis Figs. 38, 40) each play music on an audio track in
sync with the body; these tunes are written for those motions' lengths and beats: the
dance tune is 8.0 s at 120 BPM, one bar per spin of the dance (2 s), and the song is
6.4 s at 75 BPM, one beat per sway step. The synthesis is plain additive tones with
envelopes and no randomness, so ``python -m babi.tunes`` regenerates the committed WAV
files (22050 Hz, mono, 16-bit) sample for sample.
"""

from __future__ import annotations

import argparse
import io
import sys
import wave
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RATE = 22050
AUDIO_DIR = Path(__file__).parent / "motions" / "audio"

Note = tuple[int | None, float]
"""(MIDI note number or None for a rest, length in beats)."""


@dataclass(frozen=True, slots=True)
class Tune:
    name: str
    bpm: float
    seconds: float
    melody: Sequence[Note]
    bass: Sequence[Note]
    drums: bool
    vibrato: float
    """Vibrato depth in semitones (the sung tune wobbles, the dance tune does not)."""


C4, D4, E4, F4, G4, A4, B4, C5, D5, E5, F5, G5 = 60, 62, 64, 65, 67, 69, 71, 72, 74, 76, 77, 79
C3, F3, G3, A3, E3 = 48, 53, 55, 57, 52

DANCE = Tune(
    name="dance",
    bpm=120.0,
    seconds=8.0,
    melody=[
        (C5, 0.5),
        (E5, 0.5),
        (G5, 0.5),
        (E5, 0.5),
        (F5, 0.5),
        (D5, 0.5),
        (B4, 1.0),
        (C5, 0.5),
        (E5, 0.5),
        (A4, 0.5),
        (C5, 0.5),
        (D5, 1.0),
        (None, 1.0),
        (E5, 0.5),
        (G5, 0.5),
        (F5, 0.5),
        (E5, 0.5),
        (D5, 0.5),
        (F5, 0.5),
        (A4, 1.0),
        (B4, 0.5),
        (D5, 0.5),
        (G4, 0.5),
        (B4, 0.5),
        (C5, 1.5),
        (None, 0.5),
    ],
    bass=[(C3, 2.0), (G3, 2.0), (A3, 2.0), (F3, 2.0), (C3, 2.0), (F3, 2.0), (G3, 2.0), (C3, 2.0)],
    drums=True,
    vibrato=0.0,
)

SING = Tune(
    name="sing",
    bpm=75.0,
    seconds=6.4,
    melody=[
        (G4, 1.0),
        (E4, 0.5),
        (G4, 0.5),
        (A4, 1.0),
        (G4, 1.0),
        (E4, 0.5),
        (D4, 0.5),
        (E4, 0.5),
        (G4, 0.5),
        (C4, 2.0),
    ],
    bass=[(C3, 2.0), (F3, 2.0), (G3, 2.0), (C3, 2.0)],
    drums=False,
    vibrato=0.15,
)

TUNES: dict[str, Tune] = {t.name: t for t in (DANCE, SING)}


def _hz(midi: float | np.ndarray) -> np.ndarray:
    return 440.0 * 2.0 ** ((np.asarray(midi, dtype=np.float64) - 69.0) / 12.0)


def _envelope(n: int, attack: float, release: float, sustain: float = 0.7, decay: float = 0.08) -> np.ndarray:
    t = np.arange(n) / RATE
    length = n / RATE
    env = np.where(t < attack, t / max(attack, 1e-9), sustain + (1 - sustain) * np.exp(-(t - attack) / decay))
    tail = np.clip((length - t) / max(release, 1e-9), 0.0, 1.0)
    return env * tail


def _voice(midi: int, n: int, harmonics: Sequence[float], vibrato: float, attack: float, release: float) -> np.ndarray:
    t = np.arange(n) / RATE
    # Vibrato as phase modulation: integrate the wobbling frequency.
    freq = _hz(midi + vibrato * np.sin(2 * np.pi * 5.0 * t) * np.clip(t / 0.25, 0, 1))
    phase = 2 * np.pi * np.cumsum(freq) / RATE
    wave_: np.ndarray = sum((a * np.sin((k + 1) * phase) for k, a in enumerate(harmonics)), np.zeros(n))
    shaped: np.ndarray = wave_ * _envelope(n, attack, release)
    return shaped


def _line(
    notes: Sequence[Note],
    beat_s: float,
    total: int,
    harmonics: Sequence[float],
    vibrato: float,
    attack: float,
    release: float,
) -> np.ndarray:
    out = np.zeros(total)
    start = 0.0
    for midi, beats in notes:
        i0 = round(start * RATE)
        n = min(round(beats * beat_s * RATE), total - i0)
        if midi is not None and n > 0:
            out[i0 : i0 + n] += _voice(midi, n, harmonics, vibrato, attack, release)
        start += beats * beat_s
    return out


def _drums(beats: int, beat_s: float, total: int) -> np.ndarray:
    out = np.zeros(total)
    kick_n = int(0.18 * RATE)
    t = np.arange(kick_n) / RATE
    kick = np.sin(2 * np.pi * np.cumsum(50 + 90 * np.exp(-t / 0.03)) / RATE) * np.exp(-t / 0.07)
    tick_n = int(0.04 * RATE)
    tt = np.arange(tick_n) / RATE
    # A metallic tick from inharmonic partials: a hi-hat without noise, hence deterministic.
    tick = sum(np.sin(2 * np.pi * f * tt) for f in (5120.0, 6830.0, 8190.0)) * np.exp(-tt / 0.008) / 3
    for b in range(beats):
        i = round(b * beat_s * RATE)
        out[i : i + kick_n] += kick[: total - i]
        j = round((b + 0.5) * beat_s * RATE)
        if j < total:
            out[j : j + tick_n] += 0.5 * tick[: total - j]
    return out


def render(tune: Tune) -> np.ndarray:
    """The tune as int16 samples at `RATE`."""
    total = round(tune.seconds * RATE)
    beat_s = 60.0 / tune.bpm
    lead = _line(tune.melody, beat_s, total, (1.0, 0.45, 0.25, 0.12), tune.vibrato, 0.015, 0.06)
    bass = _line(tune.bass, beat_s, total, (1.0, 0.3), 0.0, 0.02, 0.1)
    mix = 0.55 * lead + 0.35 * bass
    if tune.drums:
        mix += 0.45 * _drums(int(tune.seconds / beat_s), beat_s, total)
    fade = int(0.05 * RATE)
    mix[-fade:] *= np.linspace(1.0, 0.0, fade)
    mix *= 0.8 / np.max(np.abs(mix))
    samples: np.ndarray = np.round(mix * 32767).astype("<i2")
    return samples


def wav_bytes(samples: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    with wave.open(buffer, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE)
        w.writeframes(samples.astype("<i2").tobytes())
    return buffer.getvalue()


def write(tune: Tune, directory: Path = AUDIO_DIR) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{tune.name}.wav"
    tmp = path.with_suffix(".wav.tmp")
    tmp.write_bytes(wav_bytes(render(tune)))
    tmp.replace(path)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m babi.tunes", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=AUDIO_DIR, help=f"directory (default {AUDIO_DIR})")
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"tunes to write (default all: {', '.join(TUNES)})")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in TUNES]
    if unknown:
        parser.error(f"unknown tune(s) {', '.join(unknown)} (tunes: {', '.join(TUNES)})")
    for name in args.names or TUNES:
        path = write(TUNES[name], args.out)
        print(f"{path}: {TUNES[name].seconds:g} s, {path.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
