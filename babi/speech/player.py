"""The `AudioPlayer` seam for motion audio tracks (the dance music, the song).

Playing is best effort by design: a robot with no sound card, or a host with no
``aplay``, still dances; the failure is logged once, clearly, and ``play`` returns.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import shutil
import wave
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from babi.errors import SpeechError
from babi.history import History

log = logging.getLogger(__name__)

HISTORY = 1000
"""Plays a `RecordingPlayer` remembers."""


@runtime_checkable
class AudioPlayer(Protocol):
    name: str

    async def play(self, path: str | Path) -> None:
        """Play a WAV file; returns when it ended, was stopped, or could not play."""

    async def stop(self) -> None:
        """Stop everything this player is playing."""


def wav_duration(path: str | Path) -> float:
    """Length of a PCM WAV file in seconds; `SpeechError` if it is not one."""
    try:
        with wave.open(str(path), "rb") as w:
            return w.getnframes() / float(w.getframerate())
    except (OSError, EOFError, wave.Error) as exc:
        raise SpeechError(f"cannot read WAV file {path}: {exc}") from None


async def play_wav(player: AudioPlayer, path: str | Path, *, keep_time: bool) -> None:
    """Play `path`, and with `keep_time` last as long as its audio even when the player
    returned at once (no sound card): the face and turn-taking go by the utterance's
    real length."""
    loop = asyncio.get_running_loop()
    started = loop.time()
    await player.play(path)
    rest = wav_duration(path) - (loop.time() - started)
    if keep_time and rest > 0.02:
        await asyncio.sleep(rest)


class NullPlayer:
    """Plays nothing, at once (config ``audio.player = "null"``)."""

    name = "null"

    async def play(self, path: str | Path) -> None:
        log.debug("not playing %s (null player)", path)

    async def stop(self) -> None:
        return None


class SubprocessPlayer:
    """Plays through a command line, ``aplay -q FILE`` by default (``audio.player = "aplay"``).

    Cancelling `play` or calling `stop` terminates the process. A missing command, a
    missing file or a failing player (no sound card: "audio open error") is logged as a
    WARNING naming the `part` of babi that goes silent and the `setting` that changes it,
    the first time only (DEBUG after), and `play` returns normally: the robot still moves.
    """

    name = "aplay"

    def __init__(
        self,
        command: Sequence[str] = ("aplay", "-q"),
        *,
        part: str = "motion audio (sing, dance)",
        setting: str = "audio.command",
    ) -> None:
        if not command:
            raise SpeechError("audio player command is empty")
        self.command = tuple(command)
        self.part = part
        self.setting = setting
        self._procs: set[asyncio.subprocess.Process] = set()
        self._reported: set[str] = set()
        self.last_error: str | None = None

    @property
    def available(self) -> bool:
        return shutil.which(self.command[0]) is not None

    def missing_program(self) -> str | None:
        """The player program when it is not on PATH."""
        return None if self.available else self.command[0]

    def reported(self) -> None:
        """The missing program was reported already (`report_missing_players`): say no more."""
        self._reported.add("no-command")

    def _error(self, key: str, message: str) -> None:
        self.last_error = message
        if key in self._reported:
            log.debug("%s", message)
        else:
            self._reported.add(key)
            log.warning("%s", message)

    async def play(self, path: str | Path) -> None:
        path = Path(path)
        if not path.is_file():
            self._error(f"missing:{path}", f"audio file {path} does not exist; not playing it")
            return
        exe = shutil.which(self.command[0])
        if exe is None:
            self._error(
                "no-command",
                f"{self.command[0]!r} not found on PATH: {self.part} is silent "
                f"(install alsa-utils for aplay, or set {self.setting})",
            )
            return
        proc = await asyncio.create_subprocess_exec(
            exe,
            *self.command[1:],
            str(path),
            stdin=asyncio.subprocess.DEVNULL,
            stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.PIPE,
        )
        self._procs.add(proc)
        try:
            _, stderr = await proc.communicate()
        except asyncio.CancelledError:
            await self._end(proc)
            raise
        finally:
            self._procs.discard(proc)
        if proc.returncode not in (0, -15):
            lines = [ln for ln in stderr.decode(errors="replace").splitlines() if ln.strip()]
            detail = lines[-1] if lines else f"exit status {proc.returncode}"
            self._error(f"exit:{detail}", f"{self.command[0]} could not play {path.name}: {detail}")

    async def stop(self) -> None:
        await asyncio.gather(*(self._end(p) for p in list(self._procs)))

    @staticmethod
    async def _end(proc: asyncio.subprocess.Process) -> None:
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.terminate()
            try:
                async with asyncio.timeout(1.0):
                    await proc.wait()
            except TimeoutError:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
                await proc.wait()


def report_missing_players(players: Sequence[AudioPlayer | None]) -> list[str]:
    """One WARNING per missing player program, naming every part it leaves silent (at start,
    instead of one message per player at its first play); returns the programs."""
    missing: dict[str, list[SubprocessPlayer]] = {}
    for player in players:
        if isinstance(player, SubprocessPlayer):
            program = player.missing_program()
            if program is not None:
                missing.setdefault(program, []).append(player)
    for program, users in missing.items():
        parts = " and ".join(p.part for p in users)
        log.warning(
            "%r not found on PATH: %s %s silent; install alsa-utils (aplay), or set %s",
            program,
            parts,
            "is" if len(users) == 1 else "are",
            " / ".join(p.setting for p in users),
        )
        for player in users:
            player.reported()
    return list(missing)


@dataclass(slots=True)
class PlayRecord:
    """One `RecordingPlayer.play` call; times are the event loop's clock."""

    path: Path
    started: float
    duration: float | None
    ended: float | None = None
    stopped: bool = False
    error: str | None = None


class RecordingPlayer:
    """Plays nothing but keeps a record of what was played and when (``audio.player = "record"``).

    With ``realtime=True`` a play lasts as long as the file, and `stop` ends it early,
    so headless runs keep the music's timing and tests can check audio-track sync.
    """

    name = "record"

    def __init__(self, *, realtime: bool = True) -> None:
        self.realtime = realtime
        self.records: History[PlayRecord] = History(maxlen=HISTORY)
        self._stop = asyncio.Event()

    async def play(self, path: str | Path) -> None:
        loop = asyncio.get_running_loop()
        record = PlayRecord(Path(path), loop.time(), None)
        self.records.append(record)
        self._stop = self._stop if not self._stop.is_set() else asyncio.Event()
        stop = self._stop
        try:
            record.duration = wav_duration(path)
        except SpeechError as exc:
            record.error = str(exc)
            record.ended = loop.time()
            log.error("%s", exc)
            return
        try:
            if self.realtime:
                # asyncio.timeout, not wait_for: on 3.11 wait_for can swallow a cancel
                # that arrives as the inner wait completes (the stop and the cancel of
                # an interrupt come together).
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(record.duration):
                        await stop.wait()
                record.stopped = stop.is_set()
        except asyncio.CancelledError:
            record.stopped = True
            raise
        finally:
            record.ended = loop.time()

    async def stop(self) -> None:
        self._stop.set()
