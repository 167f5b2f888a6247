"""Audio sources: WAV conversion with soxr, raw PCM from pipes and files, pacing, microphone."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest

from babi.errors import AudioError
from babi.voice.capture import MicrophoneSource, PcmBufferSource, RawPcmSource, WavFileSource, read_wav_16k
from babi.voice.capture.source import Framer, frame_bytes

from ..support import MODEL, clip, needs_espeak, needs_model

REPO = Path(__file__).resolve().parents[2]


def tone(rate: int, seconds: float, freq: float = 440.0) -> np.ndarray:
    t = np.arange(int(rate * seconds)) / rate
    return 0.5 * np.sin(2 * np.pi * freq * t)


def write_wav(path: Path, x: np.ndarray, rate: int, channels: int = 1, width: int = 2) -> Path:
    data = np.repeat(x[:, None], channels, axis=1).reshape(-1)
    if width == 2:
        raw = (data * 32767).astype("<i2").tobytes()
    elif width == 1:
        raw = (data * 127 + 128).astype(np.uint8).tobytes()
    elif width == 3:
        v = (data * (2**23 - 1)).astype("<i4")
        raw = b"".join(int(s).to_bytes(3, "little", signed=True) for s in v)
    else:
        raw = (data * (2**31 - 1)).astype("<i4").tobytes()
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(width)
        w.setframerate(rate)
        w.writeframes(raw)
    return path


def peak_hz(pcm: bytes) -> float:
    x = np.frombuffer(pcm, "<i2").astype(np.float64)
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    return float(np.fft.rfftfreq(len(x), 1 / 16000)[np.argmax(spectrum)])


@pytest.mark.parametrize(
    "rate, channels, width", [(44100, 2, 2), (8000, 1, 2), (48000, 1, 3), (22050, 1, 1), (16000, 2, 4)]
)
def test_wav_is_converted_to_16k_mono(tmp_path: Path, rate: int, channels: int, width: int) -> None:
    path = write_wav(tmp_path / "t.wav", tone(rate, 1.0), rate, channels, width)
    pcm = read_wav_16k(path)
    assert abs(len(pcm) / 2 - 16000) <= 2
    assert peak_hz(pcm) == pytest.approx(440, abs=2)
    rms = np.sqrt(np.mean((np.frombuffer(pcm, "<i2") / 32768.0) ** 2))
    assert rms == pytest.approx(0.5 / np.sqrt(2), rel=0.05)


def test_resampler_removes_content_above_the_new_nyquist(tmp_path: Path) -> None:
    # A 12 kHz tone cannot exist at 16 kHz: a real resampler filters it, decimation would alias it to 4 kHz.
    path = write_wav(tmp_path / "hi.wav", tone(48000, 1.0, 12000.0), 48000)
    x = np.frombuffer(read_wav_16k(path), "<i2") / 32768.0
    assert np.sqrt(np.mean(x**2)) < 0.01


def test_bad_wav_files_raise_audio_error(tmp_path: Path) -> None:
    with pytest.raises(AudioError, match="does not exist"):
        read_wav_16k(tmp_path / "missing.wav")
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"RIFF1234NOTAWAVE")
    with pytest.raises(AudioError, match="not a PCM WAV"):
        read_wav_16k(junk)


async def test_wav_source_yields_exact_frames_with_positions(tmp_path: Path) -> None:
    path = write_wav(tmp_path / "t.wav", tone(16000, 0.1), 16000)  # 1600 samples = 3 frames + 10 ms
    async with WavFileSource(path, frame_ms=30, realtime=False) as src:
        frames = [f async for f in src]
    assert [len(f.pcm) for f in frames] == [960] * 4
    assert [round(f.pos, 3) for f in frames] == [0.03, 0.06, 0.09, 0.12]
    assert frames[-1].pcm[320:] == b"\0" * 640, "the tail is padded with silence"


@pytest.mark.looptime
async def test_realtime_pacing_releases_each_frame_at_its_capture_time() -> None:
    loop = asyncio.get_running_loop()
    src = PcmBufferSource(bytes(2 * 16000 * 3), frame_ms=20, realtime=True)
    t0 = loop.time()
    got = []
    async with src:
        async for f in src:
            got.append((loop.time() - t0, f.t - t0, f.pos))
    assert len(got) == 150
    for now, t, pos in got:
        assert now == pytest.approx(pos, abs=1e-6) and t == pytest.approx(pos, abs=1e-6)


async def test_fast_mode_does_not_wait() -> None:
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    async with PcmBufferSource(bytes(2 * 16000 * 60), realtime=False) as src:
        n = sum([1 async for _ in src])
    assert n == 2000
    assert loop.time() - t0 < 30, "60 s of audio must not be played in real time"


async def test_raw_pcm_from_a_pipe_at_8k_stereo_is_resampled() -> None:
    stereo = np.repeat(tone(8000, 1.0, 300.0)[:, None], 2, axis=1)
    payload = (stereo * 32767).astype("<i2").tobytes()
    read_fd, write_fd = os.pipe()
    reader = os.fdopen(read_fd, "rb", buffering=0)

    async def produce() -> None:
        for i in range(0, len(payload), 1000):
            await asyncio.to_thread(os.write, write_fd, payload[i : i + 1000])
        os.close(write_fd)

    producer = asyncio.create_task(produce())
    try:
        async with RawPcmSource(reader, sample_rate=8000, channels=2, frame_ms=30) as src:
            pcm = b"".join([f.pcm async for f in src])
    finally:
        await producer
        reader.close()
    assert abs(len(pcm) / 2 - 16000) < 480
    assert peak_hz(pcm[:32000]) == pytest.approx(300, abs=3)


async def test_raw_pcm_from_a_regular_file(tmp_path: Path) -> None:
    f = tmp_path / "in.raw"
    f.write_bytes((tone(16000, 0.5) * 32767).astype("<i2").tobytes())
    with f.open("rb") as stream:
        async with RawPcmSource(stream) as src:
            frames = [fr async for fr in src]
    assert b"".join(fr.pcm for fr in frames)[:16000] == f.read_bytes()[:16000]
    assert round(frames[-1].pos, 2) == 0.51


def test_framer_cuts_odd_chunks_exactly() -> None:
    framer = Framer(10)
    out = []
    for chunk in (b"\1" * 7, b"\2" * 500, b"\3" * 140):
        out += framer.push(chunk)
    assert [len(f) for f in out] == [320, 320] and framer.pos == pytest.approx(0.02)
    tail = framer.flush()
    assert tail is not None and len(tail) == frame_bytes(10)
    assert tail[:6] == b"\3" * 6 and tail[6:] == bytes(314), "odd trailing byte dropped, rest is silence"
    assert framer.flush() is None


async def test_missing_microphone_device_lists_what_exists() -> None:
    with pytest.raises(AudioError, match=r"no input device 'no-such-mic'.*Input devices: "):
        async with MicrophoneSource("no-such-mic"):
            pass


def test_missing_portaudio_names_the_package(tmp_path: Path) -> None:
    # A fresh interpreter where loading the PortAudio library fails the way it does on a bare host.
    code = (
        "import ctypes.util, sys\n"
        "real = ctypes.util.find_library\n"
        "ctypes.util.find_library = lambda n: None if 'portaudio' in n else real(n)\n"
        "import asyncio\n"
        "from babi.voice.capture import MicrophoneSource\n"
        "from babi.errors import AudioError\n"
        "async def main():\n"
        "    async with MicrophoneSource(): pass\n"
        "try:\n"
        "    asyncio.run(main())\n"
        "except AudioError as e:\n"
        "    print(e)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert "libportaudio2" in out.stdout, out.stdout + out.stderr


MIC_PROBE = """
import asyncio, json, sys
from babi.voice.capture import MicrophoneSource
from babi.voice.frontend import VoiceFrontEnd

async def main():
    heard = []
    async def on_heard(h):
        heard.append(h.text)
    mic = MicrophoneSource("filemic", max_queued_s=120)
    front = VoiceFrontEnd(_Limited(mic, float(sys.argv[1])), on_heard=on_heard)
    await front.run()
    print(json.dumps({"heard": heard, "dropped": mic.dropped_frames}))

class _Limited:
    # The ALSA file plugin keeps delivering zeros after its input ends; stop after `seconds`.
    def __init__(self, source, seconds):
        self.source, self.seconds, self.frame_ms = source, seconds, source.frame_ms
    async def __aenter__(self):
        await self.source.__aenter__()
        return self
    async def __aexit__(self, *exc):
        await self.source.__aexit__(*exc)
    async def __aiter__(self):
        async for frame in self.source:
            yield frame
            if frame.pos >= self.seconds:
                return

asyncio.run(main())
"""


@needs_espeak
@needs_model
def test_microphone_through_a_virtual_alsa_capture_device(tmp_path: Path) -> None:
    """PortAudio -> ALSA `file` plugin reading our raw PCM: the real capture path, no sound card."""
    home = tmp_path / "home"
    home.mkdir()
    raw = tmp_path / "in.raw"
    speech = clip("open").pcm + clip("close", voice="en-gb").pcm
    raw.write_bytes(speech)
    (home / ".asoundrc").write_text(
        f'pcm.filemic {{\n type file\n slave.pcm "null"\n file "/dev/null"\n infile "{raw}"\n format "raw"\n}}\n'
    )
    env = dict(os.environ, HOME=str(home), PYTHONPATH=str(REPO), BABI_VOSK_MODEL=str(MODEL))
    seconds = len(speech) / 32000 + 1.0
    out = subprocess.run(
        [sys.executable, "-c", MIC_PROBE, str(seconds)], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr
    result = __import__("json").loads(out.stdout.strip().splitlines()[-1])
    # The plugin is not paced: it floods the queue with zeros after the file; what
    # overflows must be the newest audio, never the speech at the front.
    assert result["heard"] == ["open", "close"]
