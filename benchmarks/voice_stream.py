"""Commands in one continuous stream: does each end, or do they run on into the next?

The clips of `benchmarks/wyoming_asr.py` (6 commands, 3 espeak-ng voices, clean and white
noise at 20 dB, 0.4 s between clips) as one stream through one standalone front end per
setting, unpaced (decisions are positions in the audio, so the host's load does not move
them). A clip's command counts as heard when the first command utterance whose speech
ends in the clip is that command. In steady noise the VAD calls the noise speech, so a command
that waits for silence may never end: it runs on to ``vad.max_utterance_ms`` and takes
the next commands with it (docs/voice.md, "Endpointing").

    python benchmarks/voice_stream.py                  # the defaults, and each rule off
    python benchmarks/voice_stream.py --asr "command_stable_ms = 450" "continued_end_silence_ms = 150"
"""

from __future__ import annotations

import argparse
import asyncio
import bisect
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from wyoming_asr import corpus  # noqa: E402

DEFAULT_SETTINGS = ["", "command_stable_ms = 0", "command_stable_ms = 0\ncontinued_end_silence_ms = 150"]


async def hear_stream(pcm: bytes, texts: list[str], starts: list[float], setting: str) -> dict[str, Any]:
    from babi.config import parse_config
    from babi.intents import DEFAULT_COMMANDS, IntentMatcher
    from babi.voice.capture import PcmBufferSource
    from babi.voice.frontend import Heard
    from babi.voice.input import front_end

    voice = parse_config(f"[voice.asr]\n{setting}\n", source="--asr").voice
    asr = voice.asr
    matcher = IntentMatcher(DEFAULT_COMMANDS, language="en")
    heard: list[Heard] = []

    async def on_heard(h: Heard) -> None:
        heard.append(h)

    source = PcmBufferSource(pcm, realtime=False)
    await front_end(source, voice, matcher, on_heard, lambda: False).run()
    expected = [matcher.match(t).command for t in texts]
    first: dict[int, str] = {}
    for h in heard:
        if h.intent is not None and h.intent.is_command and h.intent.command is not None:
            # By where the speech ended: in noise the VAD opens the utterance in the previous clip's tail.
            first.setdefault(bisect.bisect_right(starts, h.pos_speech_end) - 1, h.intent.command.name)
    right = sum(1 for i, c in enumerate(expected) if c is not None and first.get(i) == c.name)
    return {
        "setting": setting.replace("\n", "; ") or "defaults",
        "command_stable_ms": asr.command_stable_ms,
        "continued_end_silence_ms": asr.continued_end_silence_ms,
        "clips": len(texts),
        "commands_heard": right,
        "utterances": len(heard),
        "end_reasons": dict(Counter(h.end_reason for h in heard)),
        "ran_on": [h.text for h in heard if h.end_reason == "max_length"],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--asr",
        nargs="+",
        default=DEFAULT_SETTINGS,
        help='[voice.asr] settings to compare, one TOML text each ("" is the defaults)',
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    pcm, texts, starts = corpus(quick=False)
    rows = []
    for setting in args.asr:
        print(f"hearing the stream with {setting.replace(chr(10), '; ') or 'the defaults'} ...", file=sys.stderr)
        rows.append(asyncio.run(hear_stream(pcm, texts, starts, setting)))
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'setting':62} {'heard':>7} {'utterances':>10}  end reasons")
    for r in rows:
        print(f"{r['setting']:62} {r['commands_heard']:>3}/{r['clips']:<3} {r['utterances']:>10}  {r['end_reasons']}")
        for text in r["ran_on"]:
            print(f"{'':62} ran on: {text!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
