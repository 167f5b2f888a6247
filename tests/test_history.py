"""Every per-request record a long-lived object keeps is bounded."""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path

import pytest

from babi.history import History
from babi.protocol import MotorCode
from babi.speech.espeak import WavFileSpeaker
from babi.speech.player import RecordingPlayer
from babi.speech.speaker import HISTORY, NullSpeaker
from firmware_emulator.emulator import Emulator


def test_history_is_a_list_that_forgets_its_oldest_items() -> None:
    h: History[int] = History(maxlen=8)
    for i in range(1000):
        h.append(i)
        assert len(h) <= 10
    assert h[-1] == 999 and h == list(range(1000 - len(h), 1000)) and h.dropped == 1000 - len(h)
    h.extend(range(5))
    assert h[-5:] == [0, 1, 2, 3, 4]
    assert History(range(100), maxlen=3) == [97, 98, 99]
    with pytest.raises(ValueError, match="maxlen"):
        History(maxlen=0)


def test_the_emulator_keeps_its_newest_frames_and_trail() -> None:
    emu = Emulator(frames_max=50, trail_max=100)
    codes = [MotorCode.parse("01200+"), MotorCode.parse("00000+")]
    for i in range(2000):
        emu.feed(str(codes[i % 2]).encode(), i * 0.01)
    assert 50 <= len(emu.frames) <= 62 and emu.frames[-1][0] == pytest.approx(19.99)
    assert len(emu.trajectory) <= 125 and emu.trajectory[-1][0] == pytest.approx(19.99, abs=0.03)
    assert emu.frame_count == 2000  # the counters still count everything


async def test_speakers_and_players_remember_a_bounded_number(tmp_path: Path) -> None:
    speaker = NullSpeaker(realtime=False)
    await speaker.start()
    for i in range(HISTORY + 500):
        await speaker.speak(f"line {i}")
    assert len(speaker.spoken) <= HISTORY * 5 // 4 and speaker.spoken[-1] == f"line {HISTORY + 499}"
    await speaker.stop()
    player = RecordingPlayer(realtime=False)
    wav = Path(__file__).parent.parent / "babi" / "motions" / "audio" / "dance.wav"
    for _ in range(1300):
        await player.play(wav)
    assert len(player.records) <= 1250


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="needs espeak-ng")
async def test_the_wav_speaker_keeps_only_its_newest_files(tmp_path: Path) -> None:
    speaker = WavFileSpeaker(tmp_path / "wav", keep_files=3)
    await speaker.start()
    for i in range(6):
        await speaker.speak(f"number {i}")
    await asyncio.sleep(0)
    files = sorted(p.name for p in (tmp_path / "wav").glob("*.wav"))
    assert len(files) == 3 and files[-1].startswith("0006-")
    await speaker.stop()
