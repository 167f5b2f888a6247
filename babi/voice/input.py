"""The daemon's ears: heard utterances go into the same pipeline as `babi say`.

`VoiceInput` runs the voice front end on the microphone for as long as the daemon runs
(config ``voice.input = "mic"``); `listen_file` serves a `babi listen FILE` request. Both
submit each `Heard` to the intent stage the moment it is recognized (`Hearing.submit`), so
a "stop" never waits for the answer to what was said before it, and then measure, from
the end of speech, when the text was final, when the intent was known and when the first
code of the motion left for the wire (`Hearing.record`).
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import random
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, Self

from babi.config import AsrConfig, VoiceConfig
from babi.errors import BabiError
from babi.events import CodeSent, EventBus, WakeWordDetected
from babi.intents import IntentMatcher
from babi.languages import MultilingualMatcher
from babi.link import Backoff
from babi.pipeline.intent import IntentStage
from babi.pipeline.utterance import Utterance
from babi.voice.asr import Alternative, Recognizer, RecognizerFactory, StreamingRecognizer
from babi.voice.capture import MicrophoneSource, WavFileSource
from babi.voice.capture.microphone import refresh_devices
from babi.voice.fallback import FallbackRecognizer, ServiceHealth
from babi.voice.frontend import Commands, Heard, VoiceFrontEnd
from babi.voice.record import record_from
from babi.voice.wake import WakeDetection, WakeGate, WakeTap, create_wake_detector

log = logging.getLogger(__name__)

FIRST_CODE_WAIT_S = 2.0


class Hearing:
    """One heard utterance in the pipeline: submitted at once, its record awaited apart."""

    def __init__(self, heard: Heard, intents: IntentStage, bus: EventBus, *, paced: bool) -> None:
        self.heard = heard
        self.paced = paced
        loop = asyncio.get_running_loop()
        self._first_code: asyncio.Future[CodeSent] = loop.create_future()
        self._remove = bus.add_listener(self._on_code, CodeSent)
        try:
            self.utterance: Utterance = intents.submit(heard.text, source="voice", intent=heard.intent)
        except BaseException:
            self._remove()
            raise

    def _on_code(self, event: CodeSent) -> None:
        if not self._first_code.done() and event.motion is not None and not event.keepalive and not event.code.is_stop:
            self._first_code.set_result(event)

    async def record(self) -> dict[str, Any]:
        """The `babi listen` record: text, intent, reply and timings from the end of speech."""
        try:
            reply = await self.utterance.reply
            code: CodeSent | None = None
            if reply.motion:
                try:
                    async with asyncio.timeout(FIRST_CODE_WAIT_S):
                        code = await self._first_code
                except TimeoutError:
                    log.warning("no code on the wire for %s within %g s", reply.motion, FIRST_CODE_WAIT_S)
        finally:
            self._remove()
        heard = self.heard
        record = record_from(heard, paced=self.paced)
        record.extra = {"intent": reply.intent, "command": reply.command, "reply": reply.text, "motion": reply.motion}
        if self.paced:
            end = heard.t_speech_end
            record.extra["timings_ms"] = {
                "final_text": round((heard.t_final - end) * 1000, 1),
                "intent": round((reply.t_intent - end) * 1000, 1),
                "first_code": round((code.t - end) * 1000, 1) if code else None,
            }
        return asdict(record)


class _WatchedMicrophone(MicrophoneSource):
    """A microphone that says when it opened: the device works again."""

    def __init__(self, on_open: Callable[[], None], *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._on_open = on_open

    async def __aenter__(self) -> Self:
        await super().__aenter__()
        self._on_open()
        return self


class VoiceInput:
    """The microphone as a pipeline input.

    A missing or broken microphone is not fatal: the daemon goes on text-only, says what
    to fix once (a WARNING; DEBUG after), shows it in `babi status`, and tries the device
    again with backoff, re-reading the device list each time, so a USB microphone plugged
    in later is used. A device that goes away while in use is tried again the same way."""

    RETRY = Backoff(initial_s=1.0, max_s=30.0, jitter=0.1)

    def __init__(
        self,
        config: VoiceConfig,
        intents: IntentStage,
        bus: EventBus,
        *,
        commands: Commands,
        is_speaking: Callable[[], bool],
        ears: Ears | None = None,
        retry: Backoff | None = None,
    ) -> None:
        self.config = config
        self.intents = intents
        self.bus = bus
        self.commands = commands
        self.is_speaking = is_speaking
        self.retry = retry or self.RETRY
        self.heard = 0
        self.error: str | None = None
        self.ears = ears or Ears(config, intents, bus, phrases_of(commands, config.asr.lang))
        self.attempts = 0
        self.retry_at: float | None = None
        self._logging: set[asyncio.Task[None]] = set()
        self._rng = random.Random()

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        failures = 0
        try:
            while True:
                self.attempts += 1
                heard_before = self.heard
                started = loop.time()
                try:
                    await self._listen()
                    problem = "the microphone stopped delivering audio (unplugged?)"
                except asyncio.CancelledError:
                    raise
                except Exception as exc:  # PortAudio, cffi, ALSA: whatever the device does
                    problem = str(exc) if isinstance(exc, BabiError) else f"{type(exc).__name__}: {exc}"
                if self.heard > heard_before or loop.time() - started > 60:
                    failures = 0  # it worked for a while: start the backoff again
                delay = self.retry.delay(failures, self._rng)
                self._failed(problem, first=failures == 0 and self.error is None, delay=delay)
                self.retry_at = loop.time() + delay
                failures += 1
                await asyncio.sleep(delay)
                await asyncio.to_thread(refresh_devices)
        finally:
            for task in self._logging:
                task.cancel()

    async def _listen(self) -> None:
        source = _WatchedMicrophone(self._opened, self.config.device or None, frame_ms=self.config.vad.frame_ms)
        front = front_end(
            self.ears.tap(source), self.config, self.commands, self._on_heard, self.is_speaking, self.ears.recognizer
        )
        await front.run()

    def _opened(self) -> None:
        if self.error is not None:
            log.warning("microphone %s works now; listening", self.config.device or "(default)")
            self.error = None
            self.retry_at = None

    def _failed(self, problem: str, *, first: bool, delay: float) -> None:
        self.error = problem
        if first:
            log.warning(
                "voice input off, text only: %s. Plug in a microphone or fix voice.device (`babi doctor` "
                "lists the devices); babi tries again every %g s at most",
                problem,
                self.retry.max_s,
            )
        else:
            log.debug("microphone still unavailable (%s); next try in %.1f s", problem, delay)

    async def _on_heard(self, heard: Heard) -> None:
        admitted = await self.ears.admit(heard)
        if admitted is None:
            return
        self.heard += 1
        hearing = Hearing(admitted, self.intents, self.bus, paced=True)
        task = asyncio.create_task(self._log(hearing), name="babi-voice-record")
        self._logging.add(task)
        task.add_done_callback(self._logging.discard)

    @staticmethod
    async def _log(hearing: Hearing) -> None:
        try:
            record = await hearing.record()
        except BabiError as exc:
            log.info("heard %r -> %s", hearing.heard.text, exc)
            return
        log.info("heard %r -> %s %s", hearing.heard.text, record["extra"]["intent"], record["extra"]["reply"])

    def status(self) -> dict[str, object]:
        loop = asyncio.get_running_loop()
        retry_in = None if self.retry_at is None or self.error is None else max(0.0, self.retry_at - loop.time())
        return {
            "input": "mic",
            "device": self.config.device or "default",
            "state": "text only, retrying" if self.error else "listening",
            "heard": self.heard,
            "error": self.error,
            "attempts": self.attempts,
            "retry_in_s": None if retry_in is None else round(retry_in, 1),
            **self.ears.status(),
        }


class Ears:
    """What sits around the front end when config asks for it: a remote recognizer with
    the local one behind it (``voice.asr.backend = "wyoming"``) and the wake word gate
    (``voice.wake``). Shared by the microphone and `babi listen FILE`."""

    def __init__(self, config: VoiceConfig, intents: IntentStage, bus: EventBus, commands: list[str]) -> None:
        self.config = config
        self.bus = bus
        self.commands = commands
        matcher = intents.matcher
        self.gate = WakeGate(
            config.wake, stop_words=config.stop_words, is_command=lambda text: matcher.match(text).is_command
        )
        self.health = ServiceHealth(config.asr.uri, config.asr.retry_s) if config.asr.backend == "wyoming" else None

    @property
    def recognizer(self) -> RecognizerFactory:
        """How the front end makes its recognizer (`recognizer_factory`), this daemon's
        service health shared by every one it makes."""
        return recognizer_factory(self.config, self.health)

    def tap(self, source: Any) -> Any:
        """`source` with the wake word detector listening in; a new stream starts asleep
        (one stream at a time: the microphone, or one `babi listen` file)."""
        if not self.config.wake.enabled:
            return source
        self.gate.reset()
        return WakeTap(source, create_wake_detector(self.config.wake), self._woke)

    def _woke(self, detection: WakeDetection) -> None:
        self.gate.woke(detection)
        loop = asyncio.get_running_loop()
        self.bus.publish(WakeWordDetected(t=loop.time(), name=detection.name, engine=detection.engine))

    async def admit(self, heard: Heard) -> Heard | None:
        """`heard` as the pipeline should get it, or None when the wake word gate says no."""
        wait = self.config.wake.timeout_s / 4 if self.config.wake.engine == "wyoming" else 0.0
        text = await self.gate.admit(heard.text, heard.pos_speech_start, heard.pos_speech_end, wait_s=wait)
        if text is None:
            log.debug("not woken: ignoring %r", heard.text)
            return None
        if text == heard.text:
            return heard
        # The gate cut the wake word off: the front end's decision was on the whole
        # utterance, so the intent stage decides on what is left.
        return dataclasses.replace(heard, text=text, intent=None)

    def status(self) -> dict[str, object]:
        status: dict[str, object] = {"asr": self.health.status() if self.health else {"backend": "vosk"}}
        if self.config.wake.enabled:
            status["wake"] = self.gate.status()
        return status


class _Deaf:
    """No local fallback (``voice.asr.fallback = false``): nothing is heard while the service is down."""

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, *exc: object) -> None:
        return None

    async def begin(self) -> None:
        return None

    async def accept(self, pcm: bytes, free_pcm: bytes | None = None) -> str:
        return ""

    async def finish_grammars(self) -> tuple[list[Alternative], list[Alternative]]:
        return [], []

    def finish_free_later(self) -> asyncio.Future[str | None]:
        done: asyncio.Future[str | None] = asyncio.get_running_loop().create_future()
        done.set_result("")
        return done

    async def finish_free(self) -> str | None:
        return ""

    async def reset(self) -> None:
        return None


def phrases_of(commands: Commands, language: str) -> list[str]:
    """The command phrases of `commands` in `language` (what a remote recognizer is given)."""
    from babi.intents import command_phrases

    if commands is None:
        return list(command_phrases(None, language))
    if isinstance(commands, IntentMatcher | MultilingualMatcher):
        return list(command_phrases(commands.commands, language))
    return [str(c) for c in commands]


def recognizer_factory(config: VoiceConfig, health: ServiceHealth | None = None) -> RecognizerFactory:
    """The local recognizer, or (``voice.asr.backend = "wyoming"``) the service with the
    local one behind it, both for the grammar the front end asks for."""
    asr = config.asr
    if asr.backend != "wyoming":
        return Recognizer
    service = health or ServiceHealth(asr.uri, asr.retry_s)

    def make(
        config: AsrConfig, phrases: list[str], *, alternatives: int = 0, cleaned_grammar: bool = False
    ) -> StreamingRecognizer:
        from babi.wyoming.asr_client import WyomingRecognizer

        remote = WyomingRecognizer(
            asr.uri,
            phrases,
            alternatives=alternatives,
            cleaned_grammar=cleaned_grammar,
            language=config.lang,
            timeout_s=asr.timeout_s,
        )
        local: StreamingRecognizer = (
            Recognizer(config, phrases, alternatives=alternatives, cleaned_grammar=cleaned_grammar)
            if asr.fallback
            else _Deaf()
        )
        return FallbackRecognizer(remote, local, health=service)

    return make


def front_end(
    source: Any,
    config: VoiceConfig,
    commands: Commands,
    on_heard: Callable[[Heard], Any],
    is_speaking: Callable[[], bool],
    make_recognizer: RecognizerFactory = Recognizer,
) -> VoiceFrontEnd:
    """The front end the daemon builds for `config`, whatever the source."""
    return VoiceFrontEnd(
        source,
        config.vad,
        config.asr,
        commands=commands,
        on_heard=on_heard,
        is_speaking=is_speaking if config.half_duplex else (lambda: False),
        stop_words=config.stop_words,
        cleanup=config.cleanup,
        make_recognizer=make_recognizer,
        decision=config.decision,
    )


async def listen_file(
    path: Path,
    config: VoiceConfig,
    intents: IntentStage,
    bus: EventBus,
    *,
    commands: Commands,
    realtime: bool,
    is_speaking: Callable[[], bool],
    ears: Ears | None = None,
) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """The records of what was heard in the WAV file at `path` (checked by `probe_wav`
    first), and how many utterances were dropped, by reason (half duplex: "while_speaking")."""
    hearings: list[Hearing] = []
    ears = ears or Ears(config, intents, bus, phrases_of(commands, config.asr.lang))

    asleep = 0

    async def on_heard(heard: Heard) -> None:
        nonlocal asleep
        admitted = await ears.admit(heard)
        if admitted is None:
            asleep += 1
        else:
            hearings.append(Hearing(admitted, intents, bus, paced=realtime))

    source = ears.tap(WavFileSource(path, frame_ms=config.vad.frame_ms, realtime=realtime))
    try:
        front = front_end(
            source, config, commands, on_heard, is_speaking if realtime else (lambda: False), ears.recognizer
        )
        await front.run()
    finally:
        results = await asyncio.gather(*(h.record() for h in hearings), return_exceptions=True)
    records = []
    for hearing, result in zip(hearings, results, strict=True):
        if isinstance(result, BaseException):
            log.warning("no answer to %r: %s", hearing.heard.text, result)
        else:
            records.append(result)
    dropped = dict(front.stats.dropped)
    if asleep:
        dropped["asleep"] = asleep
    return records, dropped
