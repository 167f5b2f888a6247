"""The daemon's ears: heard utterances go into the same pipeline as `babi say`.

`VoiceInput` runs the voice front end on the microphone for as long as the daemon runs
(config ``voice.input = "mic"``); `listen_file` serves a `babi listen FILE` request. Both
hand each `Heard` to `hear`, which submits the text to the intent stage and measures, from
the end of speech, when the text was final, when the intent was known and when the first
code of the motion left for the wire.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

from babi.audio import MicrophoneSource, WavFileSource
from babi.config import VoiceConfig
from babi.errors import BabiError
from babi.events import CodeSent, EventBus
from babi.pipeline import IntentStage
from babi.voice import Heard, VoiceFrontEnd, record_from

log = logging.getLogger(__name__)


async def hear(heard: Heard, intents: IntentStage, bus: EventBus, *, paced: bool) -> dict[str, Any]:
    """Submit `heard` and return its record with intent, reply and timings."""
    loop = asyncio.get_running_loop()
    first_code: asyncio.Future[CodeSent] = loop.create_future()

    def on_code(event: CodeSent) -> None:
        if not first_code.done() and event.motion is not None and not event.keepalive and not event.code.is_stop:
            first_code.set_result(event)

    remove = bus.add_listener(on_code, CodeSent)  # type: ignore[arg-type]
    try:
        utterance = intents.submit(heard.text, source="voice")
        reply = await utterance.reply
        code: CodeSent | None = None
        if reply.motion:
            try:
                async with asyncio.timeout(2.0):
                    code = await first_code
            except TimeoutError:
                log.warning("no code on the wire for %s within 2 s", reply.motion)
    finally:
        remove()
    record = record_from(heard, paced=paced)
    record.extra = {"intent": reply.intent, "command": reply.command, "reply": reply.text, "motion": reply.motion}
    if paced:
        end = heard.t_speech_end
        record.extra["timings_ms"] = {
            "final_text": round((heard.t_final - end) * 1000, 1),
            "intent": round((reply.t_intent - end) * 1000, 1),
            "first_code": round((code.t - end) * 1000, 1) if code else None,
        }
    return asdict(record)


class VoiceInput:
    """The microphone as a pipeline input; a missing microphone leaves the daemon text-only."""

    def __init__(
        self,
        config: VoiceConfig,
        intents: IntentStage,
        bus: EventBus,
        *,
        commands: list[str],
        is_speaking: Callable[[], bool],
    ) -> None:
        self.config = config
        self.intents = intents
        self.bus = bus
        self.commands = commands
        self.is_speaking = is_speaking
        self.heard = 0
        self.error: str | None = None

    async def run(self) -> None:
        source = MicrophoneSource(self.config.device or None, frame_ms=self.config.vad.frame_ms)
        front = VoiceFrontEnd(
            source,
            self.config.vad,
            self.config.asr,
            commands=self.commands,
            on_heard=self._on_heard,
            is_speaking=self.is_speaking if self.config.half_duplex else (lambda: False),
            stop_words=self.config.stop_words,
            cleanup=self.config.cleanup,
        )
        try:
            await front.run()
        except BabiError as exc:
            self.error = str(exc)
            log.error("voice input off, text only: %s", exc)

    async def _on_heard(self, heard: Heard) -> None:
        self.heard += 1
        record = await hear(heard, self.intents, self.bus, paced=True)
        log.info("heard %r -> %s %s", heard.text, record["extra"]["intent"], record["extra"]["reply"])

    def status(self) -> dict[str, object]:
        return {"input": "mic", "device": self.config.device or "default", "heard": self.heard, "error": self.error}


async def listen_file(
    path: Path,
    config: VoiceConfig,
    intents: IntentStage,
    bus: EventBus,
    *,
    commands: list[str],
    realtime: bool,
    is_speaking: Callable[[], bool],
) -> list[dict[str, Any]]:
    if not path.is_file():
        raise BabiError(f"no such WAV file on the daemon's host: {path}")
    records: list[dict[str, Any]] = []

    async def on_heard(heard: Heard) -> None:
        records.append(await hear(heard, intents, bus, paced=realtime))

    source = WavFileSource(path, frame_ms=config.vad.frame_ms, realtime=realtime)
    front = VoiceFrontEnd(
        source,
        config.vad,
        config.asr,
        commands=commands,
        on_heard=on_heard,
        is_speaking=is_speaking if config.half_duplex and realtime else (lambda: False),
        stop_words=config.stop_words,
        cleanup=config.cleanup,
    )
    await front.run()
    return records
