"""`Pyttsx3Speaker`: pyttsx3 (espeak-ng on Linux, SAPI5 on Windows, NSSpeech on macOS).

pyttsx3 is blocking and not thread-safe, so it lives in ONE dedicated thread fed by a
queue, and only one ``runAndWait`` ever runs. ``runAndWait`` may return while espeak is
still working on its own thread (FIELD-NOTES), so each utterance waits for pyttsx3's
``finished-utterance`` callback before the next one starts.

Two ways to make sound:
- ``player=None``: pyttsx3 plays itself. An interrupt calls ``engine.stop()`` on the
  drivers where that is safe (SAPI5, NSSpeech, dummy). Not on espeak: in pyttsx3 2.99 its
  ``stop()`` from another thread can leave a stop flag set that cancels the next
  utterance, after which ``runAndWait`` never returns (reproduced here in 2 of 2 tries),
  and it could not cut the ``aplay`` that the espeak driver runs through ``os.system``
  anyway. So on espeak an interrupt returns at once and the worker lets the current
  sentence run out.
- ``player=SubprocessPlayer()`` (the default on Linux through `create_speaker`): pyttsx3
  renders a WAV (``save_to_file``, fast) and babi's own player plays it, so an interrupt
  silences the robot at once and a missing sound card is reported once, clearly.

If the engine ever stops answering, `speak` raises `SpeechError` after a deadline and
the speaker stays broken (every later `speak` raises at once), so the daemon can turn
speech off instead of hanging.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import queue
import sys
import tempfile
import threading
from concurrent.futures import Future
from pathlib import Path
from typing import Any, ClassVar

from babi.errors import SpeechError
from babi.speech.player import AudioPlayer, play_wav
from babi.speech.speaker import SpeakerBase, SpeechEventCallback, estimate_duration

log = logging.getLogger(__name__)

_Job = tuple[str, "str | None", "Path | None", "Future[None]"]


def _platform_driver() -> str:
    if sys.platform == "win32":
        return "sapi5"
    if sys.platform == "darwin":
        return "nsss"
    return "espeak"


class Pyttsx3Speaker(SpeakerBase):
    """Config ``speech.engine = "pyttsx3"``, ``speech.voice``, ``speech.rate_wpm``,
    ``speech.volume``; `driver` is pyttsx3's driver name (None: the platform's).

    With a `player`, ``keep_time`` makes each utterance last as long as its audio even
    when the player returns early because it could not play.
    """

    name = "pyttsx3"
    default_voices: ClassVar[dict[str, str]] = {"zh": "sit/cmn"}
    _running: ClassVar[Pyttsx3Speaker | None] = None

    def __init__(
        self,
        *,
        driver: str | None = None,
        voice: str | None = None,
        rate_wpm: int | None = None,
        volume: float | None = None,
        player: AudioPlayer | None = None,
        keep_time: bool = True,
        max_utterance_s: float = 60.0,
        on_event: SpeechEventCallback | None = None,
    ) -> None:
        super().__init__(on_event=on_event)
        self.driver = driver
        self.voice = voice
        self.rate_wpm = rate_wpm
        self.volume = volume
        self.player = player
        self.keep_time = keep_time
        self.max_utterance_s = max_utterance_s
        self._jobs: queue.Queue[_Job | None] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._engine: Any = None
        self._finished = threading.Event()
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._count = 0
        self._broken: str | None = None
        self._safe_stop = (driver or _platform_driver()) != "espeak"
        self._base_voice: Any = None
        self._current_voice: Any = None

    async def start(self) -> None:
        if self._thread is not None:
            return
        if Pyttsx3Speaker._running is not None:
            raise SpeechError("another Pyttsx3Speaker is running; pyttsx3 allows one engine per process")
        ready: Future[None] = Future()
        self._thread = threading.Thread(target=self._worker, args=(ready,), name="babi-pyttsx3", daemon=True)
        self._thread.start()
        try:
            await asyncio.wrap_future(ready)
        except SpeechError:
            await asyncio.to_thread(self._thread.join, 5.0)
            self._thread = None
            raise
        Pyttsx3Speaker._running = self
        if self.player is not None:
            self._tmp = tempfile.TemporaryDirectory(prefix="babi-tts-")

    async def stop(self) -> None:
        await self.interrupt()
        thread, self._thread = self._thread, None
        if thread is not None:
            self._jobs.put(None)
            await asyncio.to_thread(thread.join, 5.0)
        if Pyttsx3Speaker._running is self:
            Pyttsx3Speaker._running = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    async def _say(self, text: str, voice: str | None = None) -> None:
        if self._thread is None:
            raise SpeechError("Pyttsx3Speaker.speak() before start()")
        if self._broken is not None:
            raise SpeechError(self._broken)
        path = None
        if self._tmp is not None:
            self._count += 1
            path = Path(self._tmp.name) / f"utterance-{self._count:05d}.wav"
        done: Future[None] = Future()
        self._jobs.put((text, voice, path, done))
        deadline = 10.0 + self._limit(text) * (1 + self._jobs.qsize())
        try:
            async with asyncio.timeout(deadline):
                await asyncio.wrap_future(done)
        except TimeoutError:
            self._broken = f"pyttsx3 stopped answering (no result within {deadline:.0f} s); speech is off"
            raise SpeechError(self._broken) from None
        if path is not None and self.player is not None:
            try:
                await play_wav(self.player, path, keep_time=self.keep_time)
            finally:
                path.unlink(missing_ok=True)

    async def _interrupt_engine(self) -> None:
        engine = self._engine
        if engine is not None and self._safe_stop and self.player is None:
            with contextlib.suppress(Exception):
                engine.stop()
            self._finished.set()
        if self.player is not None:
            await self.player.stop()

    # --- the worker thread ---------------------------------------------------------

    def _worker(self, ready: Future[None]) -> None:
        try:
            import pyttsx3

            engine = pyttsx3.init(self.driver) if self.driver else pyttsx3.init()
            _quiet_espeak_driver()
            if self.voice is not None:
                engine.setProperty("voice", self.voice)
            self._base_voice = engine.getProperty("voice")
            self._current_voice = self._base_voice
            if self.rate_wpm is not None:
                engine.setProperty("rate", self.rate_wpm)
            if self.volume is not None:
                engine.setProperty("volume", self.volume)
            token = engine.connect("finished-utterance", self._on_finished)
        except Exception as exc:
            ready.set_exception(
                SpeechError(
                    f"pyttsx3 could not start (driver {self.driver or 'default'}): "
                    f"{type(exc).__name__}: {exc}; is espeak-ng (libespeak-ng1) installed?"
                )
            )
            return
        self._engine = engine
        ready.set_result(None)
        try:
            while (job := self._jobs.get()) is not None:
                self._run_job(engine, *job)
        finally:
            engine.disconnect(token)
            self._engine = None

    def _limit(self, text: str) -> float:
        return min(self.max_utterance_s, 5.0 + 3.0 * estimate_duration(text))

    def _on_finished(self, name: str, completed: bool) -> None:
        self._finished.set()

    def _run_job(self, engine: Any, text: str, voice: str | None, path: Path | None, done: Future[None]) -> None:
        if not done.set_running_or_notify_cancel():
            return
        self._finished.clear()
        try:
            wanted = voice or self._base_voice
            if wanted != self._current_voice:
                engine.setProperty("voice", wanted)
                self._current_voice = wanted
            if path is None:
                engine.say(text)
            else:
                engine.save_to_file(text, str(path))
            engine.runAndWait()
            limit = self._limit(text)
            if not self._finished.wait(limit):
                raise SpeechError(f"pyttsx3 did not finish {text[:40]!r} within {limit:.0f} s")
            if path is not None and not path.is_file():
                raise SpeechError(f"pyttsx3 wrote no audio for {text[:40]!r}")
        except Exception as exc:
            done.set_exception(
                exc if isinstance(exc, SpeechError) else SpeechError(f"pyttsx3 failed: {type(exc).__name__}: {exc}")
            )
            return
        done.set_result(None)


def _quiet_espeak_driver() -> None:
    """pyttsx3 2.99's espeak driver prints "Audio saved to ..." on stdout for every WAV it
    writes; under systemd that is a journal line per utterance. Its module-level `print`
    is the only hook there is."""
    import sys

    module = sys.modules.get("pyttsx3.drivers.espeak")
    if module is not None:
        module.print = lambda *args, **kwargs: None  # type: ignore[attr-defined]
