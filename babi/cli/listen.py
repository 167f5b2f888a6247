"""`babi listen`: run the voice front end on a WAV file, stdin or the microphone.

Each utterance becomes one `UtteranceRecord`, printed as a line of text or JSON. What
turns a `Heard` into a record is an injectable `UtteranceHandler`: ``--standalone``
uses the in-process one here (text and timings only); the daemon path plugs in a
handler that also runs intent, reply and motion and fills the record's ``extra``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from collections.abc import Awaitable, Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

from babi.asr import AsrConfig, AsrMode
from babi.audio import AudioSource, MicrophoneSource, RawPcmSource, WavFileSource
from babi.errors import BabiError
from babi.vad import VadConfig
from babi.voice import DEFAULT_COMMANDS, Heard, VoiceFrontEnd


@dataclass(slots=True)
class UtteranceRecord:
    """One heard utterance as `babi listen` reports it."""

    text: str
    mode: str
    early_commit: bool
    speech_start_s: float
    """Position in the audio, seconds."""
    speech_end_s: float
    final_after_ms: float
    """Audio the recognizer needed past the end of speech before the text was final."""
    latency_ms: float | None
    """End of speech -> final text in wall time; None when the input was not paced."""
    end_reason: str
    barge_in: bool = False
    extra: dict[str, Any] = field(default_factory=dict)
    """Fields other handlers add (intent, reply, first code, ...)."""

    def as_json(self) -> str:
        return json.dumps(asdict(self), ensure_ascii=False)

    def as_text(self) -> str:
        timing = f"final {self.final_after_ms:.0f} ms of audio after end of speech"
        if self.latency_ms is not None:
            timing = f"final {self.latency_ms:.0f} ms after end of speech"
        how = "early commit" if self.early_commit else self.end_reason
        extra = "".join(f"  {k}={v}" for k, v in self.extra.items())
        return (
            f"[{self.speech_start_s:7.2f} - {self.speech_end_s:7.2f} s] {self.text!r}  "
            f"({self.mode}, {how}, {timing}){extra}"
        )


UtteranceHandler = Callable[[Heard], Awaitable[UtteranceRecord]]


def record_from(heard: Heard, *, paced: bool) -> UtteranceRecord:
    return UtteranceRecord(
        text=heard.text,
        mode=heard.mode.value,
        early_commit=heard.early_commit,
        speech_start_s=round(heard.pos_speech_start, 3),
        speech_end_s=round(heard.pos_speech_end, 3),
        final_after_ms=round((heard.pos_final - heard.pos_speech_end) * 1000, 1),
        latency_ms=round(heard.latency * 1000, 1) if paced else None,
        end_reason=heard.end_reason,
        barge_in=heard.barge_in,
    )


def standalone_handler(*, paced: bool) -> UtteranceHandler:
    async def handle(heard: Heard) -> UtteranceRecord:
        return record_from(heard, paced=paced)

    return handle


async def listen(
    source: AudioSource,
    handler: UtteranceHandler,
    *,
    vad: VadConfig,
    asr: AsrConfig,
    commands: list[str],
    out: TextIO,
    as_json: bool,
) -> int:
    """Run the front end over `source`, printing one record per utterance; returns the count."""
    count = 0

    async def on_heard(heard: Heard) -> None:
        nonlocal count
        record = await handler(heard)
        count += 1
        print(record.as_json() if as_json else record.as_text(), file=out, flush=True)

    front = VoiceFrontEnd(source, vad, asr, commands=commands, on_heard=on_heard)
    await front.run()
    return count


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "listen",
        help="recognize utterances in a WAV file, raw PCM on stdin (-) or the microphone",
        description="Run the voice front end (VAD + vosk) and print one record per utterance.",
    )
    p.add_argument("file", nargs="?", help="a WAV file (any rate/channels), or - for raw s16le PCM on stdin")
    p.add_argument("--mic", action="store_true", help="listen to the microphone instead of a file")
    p.add_argument("--device", help="input device name or index (default: the system default)")
    p.add_argument("--json", action="store_true", help="one JSON object per utterance")
    p.add_argument("--standalone", action="store_true", help="run in-process, without the daemon")
    p.add_argument("--fast", action="store_true", help="read the file as fast as possible, not in real time")
    p.add_argument("--rate", type=int, default=16000, help="sample rate of raw stdin PCM (default 16000)")
    p.add_argument("--channels", type=int, default=1, help="channels of raw stdin PCM (default 1)")
    p.add_argument("--model", help="vosk model folder (default: $BABI_VOSK_MODEL or the installed model)")
    p.add_argument("--lang", default="en")
    p.add_argument("--mode", choices=[m.value for m in AsrMode], default=AsrMode.BOTH.value)
    p.add_argument("--commands", help="comma-separated command phrases (default: the built-in list)")
    p.add_argument("--early-commit-ms", type=int, default=AsrConfig().early_commit_ms,
                   help="stability of a command partial before early commit; 0 = off")
    p.add_argument("--early-commit-silence-ms", type=int, default=AsrConfig().early_commit_silence_ms)
    p.add_argument("--end-silence-ms", type=int, default=VadConfig().end_silence_ms)
    p.add_argument("--aggressiveness", type=int, default=VadConfig().aggressiveness, choices=range(4))
    p.set_defaults(func=_run)


def _source(args: argparse.Namespace, frame_ms: int) -> tuple[AudioSource, bool]:
    if args.mic:
        if args.file:
            raise BabiError("give either a FILE or --mic, not both")
        device: int | str | None = args.device
        if isinstance(device, str) and device.isdigit():
            device = int(device)
        return MicrophoneSource(device, frame_ms=frame_ms), True
    if not args.file:
        raise BabiError("nothing to listen to: give a WAV file, - for stdin, or --mic")
    if args.file == "-":
        return RawPcmSource(
            sys.stdin.buffer, sample_rate=args.rate, channels=args.channels, frame_ms=frame_ms, realtime=not args.fast
        ), not args.fast
    path = Path(args.file)
    if not path.is_file():
        raise BabiError(f"no such WAV file: {path}")
    return WavFileSource(path, frame_ms=frame_ms, realtime=not args.fast), not args.fast


def _run(args: argparse.Namespace) -> int:
    if not args.standalone:
        raise BabiError(
            "listening through the daemon is not available in this build; use --standalone to run in-process"
        )
    vad = VadConfig(aggressiveness=args.aggressiveness, end_silence_ms=args.end_silence_ms)
    asr = AsrConfig(
        model_path=Path(args.model) if args.model else None,
        lang=args.lang,
        mode=AsrMode(args.mode),
        early_commit_ms=args.early_commit_ms,
        early_commit_silence_ms=args.early_commit_silence_ms,
    )
    commands = [c.strip() for c in args.commands.split(",")] if args.commands else list(DEFAULT_COMMANDS)
    source, paced = _source(args, vad.frame_ms)
    asyncio.run(
        listen(source, standalone_handler(paced=paced), vad=vad, asr=asr, commands=commands, out=sys.stdout, as_json=args.json)
    )
    return 0
