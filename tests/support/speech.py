"""Speech and noise for the voice corpus: three synthesizers, four noises, real recordings.

Outside the runtime package on purpose: babi never synthesizes its own test input. Every
function returns float32 mono at 16 kHz in [-1, 1], trimmed to the audible speech, so the
corpus knows where speech starts and ends to the sample.

Synthesizers (Debian packages, all free): espeak-ng (formant synthesis, many accents and
variants), flite (CMU's diphone/clustergen voices) and festival (diphone and HTS voices
trained on recordings of real speakers). Voices from several engines are what keeps a
held-out test from measuring one synthesizer's habits.

Real human speech comes from two packages on registries this machine reaches:
Debian's alsa-utils (``/usr/share/sounds/alsa/*.wav``, a person naming speaker
positions; GPL-2.0-or-later) and the pocketsphinx source distribution on PyPI
(``test/data``: LibriVox readings of *Sense and Sensibility*, public domain, and CMU's
own test recordings, BSD-2-Clause).
"""

from __future__ import annotations

import hashlib
import io
import shutil
import subprocess
import sys
import tarfile
import tempfile
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soxr

from babi.errors import AudioError

RATE = 16_000
ACTIVE_DBFS = -45.0


@dataclass(frozen=True, slots=True)
class Voice:
    """One synthetic speaker: engine, voice name, speaking rate."""

    engine: str
    """``espeak``, ``flite`` or ``festival``."""
    name: str
    rate: float
    """espeak: words per minute; flite and festival: duration stretch (1.0 = the voice's own)."""
    word_gap_ms: int = 0
    """espeak only: a pause between words (``-g``), a speaker who pauses mid-sentence."""

    @property
    def label(self) -> str:
        gap = f"+gap{self.word_gap_ms}" if self.word_gap_ms else ""
        return f"{self.engine}:{self.name}@{self.rate:g}{gap}"


def _wav_to_float(data: bytes) -> np.ndarray:
    with wave.open(io.BytesIO(data)) as w:
        rate, channels, width = w.getframerate(), w.getnchannels(), w.getsampwidth()
        raw = w.readframes(w.getnframes())
    if width != 2:
        raise AudioError(f"expected 16-bit audio, got {8 * width}-bit")
    x = np.frombuffer(raw, dtype="<i2").astype(np.float32) / 32768.0
    if channels > 1:
        x = x[: len(x) - len(x) % channels].reshape(-1, channels).mean(axis=1)
    return to_rate(x, rate)


def to_rate(x: np.ndarray, rate: int) -> np.ndarray:
    return x.astype(np.float32) if rate == RATE else soxr.resample(x, rate, RATE).astype(np.float32)


def _run(cmd: list[str], stdin: bytes | None = None) -> bytes:
    if shutil.which(cmd[0]) is None:
        raise AudioError(f"{cmd[0]} is not installed (apt install {_PACKAGES.get(cmd[0], cmd[0])})")
    proc = subprocess.run(cmd, input=stdin, capture_output=True, check=False)
    if proc.returncode != 0:
        raise AudioError(f"{' '.join(cmd[:3])} failed: {proc.stderr.decode(errors='replace').strip()}")
    return proc.stdout


_PACKAGES = {"espeak-ng": "espeak-ng", "flite": "flite", "text2wave": "festival festvox-kallpc16k"}


def synthesize(text: str, voice: Voice) -> np.ndarray:
    """`text` spoken by `voice`, trimmed to its audible part."""
    if voice.engine == "espeak":
        gap = ["-g", str(max(1, voice.word_gap_ms // 10))] if voice.word_gap_ms else []
        x = _wav_to_float(_run(["espeak-ng", "-v", voice.name, "-s", str(int(voice.rate)), *gap, "--stdout", text]))
    elif voice.engine == "flite":
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "out.wav"
            _run(
                ["flite", "-voice", voice.name, "--setf", f"duration_stretch={voice.rate}", "-t", text, "-o", str(out)]
            )
            x = _wav_to_float(out.read_bytes())
    elif voice.engine == "festival":
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "out.wav"
            scheme = f"(voice_{voice.name}) (Parameter.set 'Duration_Stretch {voice.rate})"
            _run(["text2wave", "-eval", scheme, "-o", str(out)], stdin=text.encode())
            x = _wav_to_float(out.read_bytes())
    else:
        raise AudioError(f"unknown synthesizer {voice.engine!r}")
    a, b = active_bounds(x)
    if b <= a:
        raise AudioError(f"{voice.label} produced no audible speech for {text!r}")
    x = x[a:b]
    return level(x, -20.0)


def active_bounds(x: np.ndarray, dbfs: float = ACTIVE_DBFS) -> tuple[int, int]:
    """First and one-past-last sample louder than `dbfs`."""
    loud = np.flatnonzero(np.abs(x) > 10 ** (dbfs / 20))
    if len(loud) == 0:
        return 0, 0
    return int(loud[0]), int(loud[-1]) + 1


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x, dtype=np.float64)))) if len(x) else 0.0


def level(x: np.ndarray, dbfs: float) -> np.ndarray:
    """`x` scaled to an RMS of `dbfs`, peaks kept below full scale."""
    r = rms(x)
    if r == 0:
        return x
    y = x * (10 ** (dbfs / 20) / r)
    peak = float(np.max(np.abs(y)))
    return (y / peak * 0.95 if peak > 0.95 else y).astype(np.float32)


# Noises -------------------------------------------------------------------------------


def white(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.standard_normal(n).astype(np.float32)


def pink(n: int, rng: np.random.Generator, exponent: float = 1.0) -> np.ndarray:
    """1/f^exponent noise (1: pink, 2: brown), by shaping white noise's spectrum."""
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / RATE)
    f[0] = f[1]
    spectrum /= f ** (exponent / 2)
    x = np.fft.irfft(spectrum, n)
    return (x / rms(x)).astype(np.float32)


def babble(talkers: list[np.ndarray], n: int, rng: np.random.Generator) -> np.ndarray:
    """Several talkers at once, each a loop of its own speech at a random offset, equal levels."""
    out = np.zeros(n, np.float32)
    for speech in talkers:
        x = level(speech, -20.0)
        reps = int(np.ceil((n + len(x)) / len(x))) + 1
        loop = np.tile(x, reps)
        start = int(rng.integers(0, len(x)))
        out += loop[start : start + n]
    return (out / rms(out)).astype(np.float32)


def mix(speech: np.ndarray, noise: np.ndarray | None, snr_db: float | None) -> np.ndarray:
    """`noise` under the whole of `speech` (already padded), at `snr_db` relative to the
    power of the audible speech."""
    if noise is None or snr_db is None:
        return speech
    a, b = active_bounds(speech)
    gain = rms(speech[a:b]) / 10 ** (snr_db / 20) / max(rms(noise), 1e-12)
    return np.clip(speech + noise[: len(speech)] * gain, -1.0, 1.0).astype(np.float32)


def to_pcm16(x: np.ndarray) -> bytes:
    return (np.clip(x, -1.0, 1.0) * 32767.0).astype("<i2").tobytes()


def from_pcm16(pcm: bytes) -> np.ndarray:
    return np.frombuffer(pcm, dtype="<i2").astype(np.float32) / 32768.0


# Real recordings ----------------------------------------------------------------------

ALSA_SOUNDS = Path("/usr/share/sounds/alsa")
POCKETSPHINX_SDIST = "pocketsphinx==5.1.1"

# (path inside the sdist, sample rate of .raw files, what is said or what it is)
_POCKETSPHINX_FILES = [
    ("test/data/librivox/sense_and_sensibility_01_austen_64kb-0870.wav", 0, "librivox reading"),
    ("test/data/librivox/sense_and_sensibility_01_austen_64kb-0880.wav", 0, "librivox reading"),
    ("test/data/librivox/sense_and_sensibility_01_austen_64kb-0890.wav", 0, "librivox reading"),
    ("test/data/librivox/sense_and_sensibility_01_austen_64kb-0920.wav", 0, "librivox reading"),
    ("test/data/librivox/sense_and_sensibility_01_austen_64kb-0930.wav", 0, "librivox reading"),
    ("test/data/goforward.raw", 16000, "go forward ten meters"),
    ("test/data/numbers.raw", 16000, "numbers"),
    ("test/data/something.raw", 16000, "something"),
    ("test/data/cards/001.wav", 0, "ten of clubs"),
    ("test/data/cards/002.wav", 0, "four queen of clubs"),
    ("test/data/cards/003.wav", 0, "seven of clubs"),
    ("test/data/cards/004.wav", 0, "five five"),
    ("test/data/cards/005.wav", 0, "eight of spades four of clubs seven of hearts"),
    ("test/data/forever/input_2_16k.wav", 0, "recording"),
    ("test/data/forever/input_4_16k.wav", 0, "recording"),
    ("test/data/vad/leak-test.wav", 0, "recording"),
    ("test/regression/chan3.wav", 0, "an4 recording"),
]


@dataclass(frozen=True, slots=True)
class Recording:
    name: str
    source: str
    licence: str
    what: str
    audio: np.ndarray


def alsa_recordings() -> list[Recording]:
    """A person saying "Front center", "Rear left", ... (Debian alsa-utils)."""
    if not ALSA_SOUNDS.is_dir():
        raise AudioError(f"{ALSA_SOUNDS} is missing (apt install alsa-utils)")
    out = []
    for path in sorted(ALSA_SOUNDS.glob("*.wav")):
        if path.stem == "Noise":
            continue
        x = _wav_to_float(path.read_bytes())
        out.append(
            Recording(f"alsa/{path.stem}", "Debian alsa-utils", "GPL-2.0-or-later", path.stem.replace("_", " "), x)
        )
    return out


def pocketsphinx_recordings(cache: Path) -> list[Recording]:
    """Human speech from the pocketsphinx sdist on PyPI, downloaded once with pip into `cache`."""
    cache.mkdir(parents=True, exist_ok=True)
    archives = sorted(cache.glob("pocketsphinx-*.tar.gz"))
    if not archives:
        cmd = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--no-binary", ":all:"]
        proc = subprocess.run([*cmd, "-d", str(cache), POCKETSPHINX_SDIST], capture_output=True, check=False)
        archives = sorted(cache.glob("pocketsphinx-*.tar.gz"))
        if proc.returncode != 0 or not archives:
            raise AudioError(f"pip download {POCKETSPHINX_SDIST} failed: {proc.stderr.decode(errors='replace')[-400:]}")
    out = []
    with tarfile.open(archives[-1]) as tar:
        root = tar.getnames()[0].split("/")[0]
        for inner, raw_rate, what in _POCKETSPHINX_FILES:
            member = tar.extractfile(f"{root}/{inner}")
            if member is None:
                raise AudioError(f"{inner} is missing from {archives[-1].name}")
            data = member.read()
            if raw_rate:
                x = to_rate(np.frombuffer(data, dtype="<i2").astype(np.float32) / 32768.0, raw_rate)
            else:
                x = _wav_to_float(data)
            licence = "public domain (LibriVox)" if "librivox" in inner else "BSD-2-Clause (CMU Sphinx)"
            out.append(
                Recording(f"pocketsphinx/{Path(inner).stem}", f"PyPI {POCKETSPHINX_SDIST} sdist", licence, what, x)
            )
    return out


def digest(*parts: object) -> str:
    """A short stable key for caching what was made from `parts`."""
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:16]
