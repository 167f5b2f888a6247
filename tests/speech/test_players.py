"""Audio players: real subprocesses, real aplay with no sound card, the recording player."""

from __future__ import annotations

import asyncio
import logging
import shutil
import sys
import time

import pytest

from babi import tunes
from babi.errors import ConfigError, SpeechError
from babi.speech import (
    AudioConfig,
    AudioPlayer,
    NullPlayer,
    RecordingPlayer,
    SubprocessPlayer,
    create_player,
    wav_duration,
)

# A stand-in player process: reads the file like a player would, then "plays" for N seconds.
SLOW_PLAYER = (
    sys.executable,
    "-c",
    "import sys, time; open(sys.argv[-1], 'rb').read(); time.sleep(float(sys.argv[1]))",
)


def _errors(caplog) -> list[str]:
    """What the player said went wrong: WARNINGs (the robot carries on without sound)."""
    return [r.getMessage() for r in caplog.records if r.name == "babi.speech.player" and r.levelno >= logging.WARNING]


@pytest.mark.skipif(shutil.which("aplay") is None, reason="aplay (alsa-utils) not installed")
async def test_aplay_without_sound_device_logs_once_and_returns(short_wav, caplog):
    player = SubprocessPlayer(("aplay", "-q", "-D", "babi_no_such_device"))
    for _ in range(3):
        await asyncio.wait_for(player.play(short_wav), 5.0)
    errors = _errors(caplog)
    assert len(errors) == 1, errors
    assert "aplay could not play short.wav" in errors[0] and "audio open error" in errors[0]


async def test_missing_player_command_logs_once(short_wav, caplog):
    player = SubprocessPlayer(("babi-no-such-player",))
    assert isinstance(player, AudioPlayer) and not player.available
    await player.play(short_wav)
    await player.play(short_wav)
    errors = _errors(caplog)
    assert len(errors) == 1 and "'babi-no-such-player' not found on PATH: motion audio" in errors[0]
    assert "audio.command" in errors[0]


async def test_one_warning_at_start_names_every_part_a_missing_player_silences(short_wav, caplog):
    from babi.speech.player import report_missing_players

    speech = SubprocessPlayer(("babi-no-such-player",), part="speech", setting="speech.player_command")
    music = SubprocessPlayer(("babi-no-such-player", "-q"))
    assert report_missing_players([speech, None, music, RecordingPlayer()]) == ["babi-no-such-player"]
    await speech.play(short_wav)
    await music.play(short_wav)
    [warning] = _errors(caplog)
    assert "speech and motion audio (sing, dance) are silent" in warning
    assert "speech.player_command / audio.command" in warning


async def test_missing_file_logs_and_returns(tmp_path, caplog):
    await SubprocessPlayer(SLOW_PLAYER[:3] + ("0",)).play(tmp_path / "nope.wav")
    assert "nope.wav does not exist" in _errors(caplog)[0]


async def test_failing_player_reports_its_last_stderr_line(short_wav, caplog):
    failing = (
        sys.executable,
        "-c",
        "import sys; print('noise', file=sys.stderr); print('no card', file=sys.stderr); sys.exit(3)",
    )
    player = SubprocessPlayer(failing)
    await player.play(short_wav)
    assert player.last_error == f"{sys.executable} could not play short.wav: no card"


async def test_play_runs_to_the_end_and_stop_terminates(short_wav):
    player = SubprocessPlayer(SLOW_PLAYER[:3] + ("0.2",))
    t0 = time.monotonic()
    await player.play(short_wav)
    assert 0.2 <= time.monotonic() - t0 < 2.0
    player = SubprocessPlayer(SLOW_PLAYER[:3] + ("30",))
    task = asyncio.create_task(player.play(short_wav))
    await asyncio.sleep(0.3)
    t0 = time.monotonic()
    await player.stop()
    await task
    assert time.monotonic() - t0 < 1.5
    assert player.last_error is None, "a stopped play is not an error"


async def test_cancelling_play_kills_the_process(short_wav):
    player = SubprocessPlayer(SLOW_PLAYER[:3] + ("30",))
    task = asyncio.create_task(player.play(short_wav))
    await asyncio.sleep(0.3)
    (proc,) = player._procs
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert proc.returncode is not None


async def test_recording_player_keeps_timing_and_stop():
    player = RecordingPlayer()
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    task = asyncio.create_task(player.play(tunes.AUDIO_DIR / "sing.wav"))
    await asyncio.sleep(0.3)
    await player.stop()
    await task
    (record,) = player.records
    assert record.duration == pytest.approx(6.4)
    assert record.started - t0 < 0.05
    assert record.stopped and 0.25 < record.ended - record.started < 0.5
    fast = RecordingPlayer(realtime=False)
    await fast.play(tunes.AUDIO_DIR / "dance.wav")
    assert fast.records[0].duration == pytest.approx(8.0) and not fast.records[0].stopped


async def test_recording_player_records_unreadable_file(tmp_path, caplog):
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"not a wav")
    player = RecordingPlayer()
    await player.play(bad)
    assert player.records[0].error and "cannot read WAV file" in player.records[0].error
    with pytest.raises(SpeechError):
        wav_duration(bad)


async def test_null_player_and_factory():
    await NullPlayer().play("/nonexistent.wav")
    assert isinstance(create_player(AudioConfig(player="record")), RecordingPlayer)
    assert isinstance(create_player(), SubprocessPlayer)
    assert isinstance(create_player(AudioConfig(player="null")), NullPlayer)
    with pytest.raises(ConfigError, match="audio.player: must be one of .*got 'boombox'"):
        create_player(AudioConfig(player="boombox"))
