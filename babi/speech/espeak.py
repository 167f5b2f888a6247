"""`WavFileSpeaker`: each utterance becomes a WAV file, made by ``espeak-ng --stdout``.

For headless robots and tests: what BaBi says can be listened to afterwards, and its
real length is known. espeak-ng runs as an asyncio subprocess (10-80 ms per sentence),
so an interrupt just kills it.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import io
import logging
import re
import shutil
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from babi.errors import SpeechError
from babi.history import History
from babi.speech.speaker import HISTORY, SpeakerBase, SpeechEventCallback

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Utterance:
    text: str
    path: Path
    seconds: float
    voice: str = "en"


def fix_wav_header(data: bytes) -> bytes:
    """espeak-ng streams WAV with placeholder sizes; rewrite it with the true length."""
    if len(data) < 44 or data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise SpeechError(f"espeak-ng did not produce WAV audio ({len(data)} bytes)")
    pos = 12
    channels = rate = width = 0
    while pos + 8 <= len(data):
        chunk, size = data[pos : pos + 4], int.from_bytes(data[pos + 4 : pos + 8], "little")
        if chunk == b"fmt ":
            channels = int.from_bytes(data[pos + 10 : pos + 12], "little")
            rate = int.from_bytes(data[pos + 12 : pos + 16], "little")
            width = int.from_bytes(data[pos + 22 : pos + 24], "little") // 8
        elif chunk == b"data":
            pcm = data[pos + 8 :]
            break
        pos += 8 + size
    else:
        raise SpeechError("espeak-ng WAV output has no data chunk")
    if not (channels and rate and width):
        raise SpeechError("espeak-ng WAV output has no usable fmt chunk")
    pcm = pcm[: len(pcm) // (channels * width) * channels * width]
    out = io.BytesIO()
    with wave.open(out, "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(width)
        w.setframerate(rate)
        w.writeframes(pcm)
    return out.getvalue()


async def espeak_wav(text: str, *, voice: str = "en", rate_wpm: int = 170, executable: str = "espeak-ng") -> bytes:
    """WAV bytes of `text`; cancelling kills espeak-ng. The text goes in on stdin, so a
    leading dash or a quote cannot be taken for an option."""
    exe = shutil.which(executable)
    if exe is None:
        raise SpeechError(f"{executable} not found on PATH (install the espeak-ng package)")
    proc = await asyncio.create_subprocess_exec(
        exe,
        "--stdout",
        "--stdin",
        "-v",
        voice,
        "-s",
        str(rate_wpm),
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    try:
        out, err = await proc.communicate(text.encode("utf-8"))
    except asyncio.CancelledError:
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()
        raise
    if proc.returncode != 0 or not out:
        detail = err.decode(errors="replace").strip() or f"exit status {proc.returncode}"
        raise SpeechError(f"espeak-ng failed (voice {voice!r}): {detail}")
    return fix_wav_header(out)


def _slug(text: str) -> str:
    return re.sub(r"[^\w]+", "-", text.casefold(), flags=re.ASCII).strip("-")[:32] or "utterance"


class WavFileSpeaker(SpeakerBase):
    """Writes ``NNNN-slug.wav`` per utterance into `directory` (``speech.engine = "wavfile"``,
    ``speech.wav_dir``, ``speech.voice``, ``speech.rate_wpm``).

    With ``realtime=True`` `speak` also lasts as long as the audio, as a voice would. Only
    the newest `keep_files` files this speaker wrote are kept, so a long run cannot fill the disk.
    """

    name = "wavfile"
    default_voices: ClassVar[dict[str, str]] = {"zh": "cmn"}

    def __init__(
        self,
        directory: str | Path,
        *,
        voice: str = "en",
        rate_wpm: int = 170,
        realtime: bool = False,
        executable: str = "espeak-ng",
        on_event: SpeechEventCallback | None = None,
        keep_files: int = HISTORY,
    ) -> None:
        super().__init__(on_event=on_event)
        self.directory = Path(directory)
        self.keep_files = keep_files
        self._written: collections.deque[Path] = collections.deque()
        self.voice = voice
        self.rate_wpm = rate_wpm
        self.realtime = realtime
        self.executable = executable
        self.utterances: History[Utterance] = History(maxlen=HISTORY)
        self._count = 0

    async def start(self) -> None:
        if shutil.which(self.executable) is None:
            raise SpeechError(f"{self.executable} not found on PATH (install the espeak-ng package); speech is off")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SpeechError(f"cannot create speech.wav_dir {self.directory}: {exc}") from None
        self._count = len(list(self.directory.glob("[0-9][0-9][0-9][0-9]-*.wav")))

    async def _say(self, text: str, voice: str | None = None) -> None:
        data = await espeak_wav(text, voice=voice or self.voice, rate_wpm=self.rate_wpm, executable=self.executable)
        self._count += 1
        path = self.directory / f"{self._count:04d}-{_slug(text)}.wav"
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(data)
        tmp.replace(path)
        with wave.open(str(path), "rb") as w:
            seconds = w.getnframes() / w.getframerate()
        self.utterances.append(Utterance(text, path, seconds, voice or self.voice))
        self._written.append(path)
        while len(self._written) > self.keep_files:
            self._written.popleft().unlink(missing_ok=True)
        log.info("said %r -> %s (%.2f s, voice %s)", text, path, seconds, voice or self.voice)
        if self.realtime:
            await asyncio.sleep(seconds)
