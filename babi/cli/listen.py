"""`babi listen`: run the voice front end on a WAV file, stdin or the microphone.

Each utterance becomes one `UtteranceRecord`, printed as a line of text or JSON. What
turns a `Heard` into a record is an injectable `UtteranceHandler`: ``--standalone``
uses the in-process one here (the front end's decision, settings and timings); the
daemon path plugs in a handler that also runs the reply and motion and fills the
record's ``extra``. ``--standalone --config FILE`` builds the front end exactly as the
daemon does from that file (its [voice] table, its recognizer - a Wyoming service with the
local one behind it, if configured - its commands and plugins' commands), so a clip gets
the same decision in both.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import wave
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from babi.config import AsrMode, Config, VoiceConfig, load_config
from babi.errors import BabiError
from babi.intents import IntentMatcher
from babi.voice.capture import AudioSource, MicrophoneSource, RawPcmSource, WavFileSource
from babi.voice.frontend import Heard
from babi.voice.record import UtteranceHandler, UtteranceRecord, record_from


def standalone_handler(*, paced: bool) -> UtteranceHandler:
    async def handle(heard: Heard) -> UtteranceRecord:
        return record_from(heard, paced=paced)

    return handle


async def listen(
    source: AudioSource,
    handler: UtteranceHandler,
    *,
    voice: VoiceConfig,
    commands: Sequence[str] | IntentMatcher,
    out: TextIO,
    as_json: bool,
) -> int:
    """Run the daemon's front end for `voice` over `source`, printing one record per
    utterance; returns the count."""
    from babi.voice.input import front_end, recognizer_factory

    count = 0

    async def on_heard(heard: Heard) -> None:
        nonlocal count
        record = await handler(heard)
        count += 1
        print(record.as_json() if as_json else record.as_text(), file=out, flush=True)

    front = front_end(source, voice, commands, on_heard, lambda: False, recognizer_factory(voice))
    await front.run()
    return count


def commands_of(config: Config) -> IntentMatcher:
    """The daemon's command list for `config`: built-ins, plugins' and the config's own."""
    from babi.intents import DEFAULT_COMMANDS, commands_from_config, merge_commands
    from babi.plugins import PluginManager

    plugins = PluginManager()
    plugins.load_all(
        [config.resolve(d) for d in config.daemon.plugin_dirs],
        settings=config.plugins,
        disabled=config.daemon.disabled_plugins,
    )
    commands = merge_commands(
        DEFAULT_COMMANDS, plugins.registry.commands, commands_from_config(config.commands, source=config.source)
    )
    return IntentMatcher(commands, language=config.daemon.language)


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
    p.add_argument("--lang", help="override voice.asr.lang")
    p.add_argument("--socket", help="control socket of the daemon (default: $BABI_SOCKET, the runtime dir)")
    p.add_argument(
        "--config", help="with --standalone: the config file whose front end to build (default: babi's defaults)"
    )
    p.add_argument("--mode", choices=[m.value for m in AsrMode], help="override voice.asr.mode")
    p.add_argument("--commands", help="comma-separated command phrases instead of the config's command list")
    p.add_argument("--end-silence-ms", type=int, help="override voice.vad.end_silence_ms")
    p.add_argument("--aggressiveness", type=int, choices=range(4), help="override voice.vad.aggressiveness")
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
        if args.config:
            raise BabiError("--config goes with --standalone; the daemon uses the config it was started with")
        return _through_daemon(args)
    config = load_config(Path(args.config) if args.config else None)
    voice = config.voice
    vad, asr = voice.vad, voice.asr
    if args.end_silence_ms is not None or args.aggressiveness is not None:
        vad = vad.model_copy(
            update={
                "end_silence_ms": vad.end_silence_ms if args.end_silence_ms is None else args.end_silence_ms,
                "aggressiveness": vad.aggressiveness if args.aggressiveness is None else args.aggressiveness,
            }
        )
    if args.model or args.mode or args.lang:
        asr = asr.model_copy(
            update={
                "model_path": Path(args.model).expanduser() if args.model else asr.model_path,
                "mode": AsrMode(args.mode) if args.mode else asr.mode,
                "lang": args.lang or asr.lang,
            }
        )
    voice = voice.model_copy(update={"vad": vad, "asr": asr})
    commands: Sequence[str] | IntentMatcher = (
        [c.strip() for c in args.commands.split(",")] if args.commands else commands_of(config)
    )
    source, paced = _source(args, vad.frame_ms)
    asyncio.run(
        listen(
            source, standalone_handler(paced=paced), voice=voice, commands=commands, out=sys.stdout, as_json=args.json
        )
    )
    return 0


def _through_daemon(args: argparse.Namespace) -> int:
    """Send the file to the running daemon: its pipeline hears it, answers and moves."""
    from babi.client import request
    from babi.config import load_config, socket_path

    if args.mic:
        raise BabiError(
            'the daemon listens to its microphone itself (voice.input = "mic"); '
            "use `babi listen --mic --standalone` to try a microphone here"
        )
    if not args.file or args.file == "-":
        raise BabiError("give a WAV file (stdin audio works with --standalone)")
    path = Path(args.file).resolve()
    if not path.is_file():
        raise BabiError(f"no such WAV file: {path}")
    try:
        with wave.open(str(path), "rb") as w:
            seconds = w.getnframes() / w.getframerate()
    except (wave.Error, EOFError) as exc:
        raise BabiError(f"{path} is not a WAV file: {exc}") from None
    reply = asyncio.run(
        request(
            socket_path(load_config(None), args.socket, client=True),
            {"type": "listen", "path": str(path), "realtime": not args.fast},
            timeout=seconds * 1.5 + 30,
        )
    )
    if not reply.get("ok"):
        raise BabiError(str(reply.get("error")))
    dropped = reply.get("dropped") or {}
    if dropped:
        print(f"babi: dropped {_dropped(dropped)}", file=sys.stderr)
    if not reply["utterances"] and set(dropped) != {"asleep"}:
        # Nothing heard is a failure, except when the wake word gate did as configured.
        raise BabiError(
            f"nothing was heard in {path}" + (f": {_dropped(dropped)}" if dropped else " (no speech found)")
        )
    for item in reply["utterances"]:
        if args.json:
            print(json.dumps(item, ensure_ascii=False), flush=True)
        else:
            extra = item.get("extra", {})
            timings = extra.get("timings_ms") or {}
            when = "  ".join(f"{k} +{v:.0f} ms" for k, v in timings.items() if v is not None)
            print(
                f"[{item['speech_start_s']:7.2f} - {item['speech_end_s']:7.2f} s] {item['text']!r} -> "
                f"{extra.get('intent')}: {extra.get('reply')!r}"
                f"{'  motion ' + extra['motion'] if extra.get('motion') else ''}{'  ' + when if when else ''}"
            )
    return 0


DROP_REASONS = {
    "while_speaking": "heard while BaBi was speaking (voice.half_duplex lets only stop words through then)",
    "asleep": "heard while BaBi was asleep (no wake word before it: voice.wake)",
    "too_short": "too short for speech (voice.vad.min_speech_ms)",
    "empty": "with no words recognized",
}


def _dropped(dropped: dict[str, int]) -> str:
    return "; ".join(
        f"{count} utterance{'s' if count != 1 else ''} {DROP_REASONS.get(why, why)}" for why, count in dropped.items()
    )
