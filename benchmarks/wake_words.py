"""Wake word detection on espeak-ng speech: pymicro-wakeword in-process and openWakeWord
over Wyoming, through babi's own detectors (`babi.voice.wake`, `babi.wyoming.wake_client`).

Each model hears its phrase in 4 voices at 2 rates, and 12 other utterances (commands and
chat in two voices) that must not wake it. Nothing is tuned: the models' own thresholds
are used, so there is no tuning split; this says how the shipped models do on synthetic
speech, not on people (who are what users bring). The Wyoming stream is paced at real
time (openWakeWord drops audio that comes faster, see docs/integrations.md), so that part
takes about a minute and a half; `--unpaced` sends it as fast as possible to show that.

    python benchmarks/wake_words.py [--json] [--no-wyoming] [--unpaced]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from babi.voice.wake import MicroWakeDetector, WakeDetector  # noqa: E402
from babi.wyoming.wake_client import WyomingWakeDetector  # noqa: E402
from tests.support.clips import make_clip  # noqa: E402
from tests.wyoming.services import ensure_openwakeword_venv, openwakeword  # noqa: E402

MODELS = {
    # babi/micro name: (phrase, openWakeWord name)
    "alexa": ("alexa", "alexa"),
    "hey_jarvis": ("hey jarvis", "hey_jarvis"),
    "okay_nabu": ("okay nabu", "ok_nabu"),
    "hey_mycroft": ("hey mycroft", "hey_mycroft"),
}
VOICES = ["en-us", "en", "en-us+f3", "en+m3"]
RATES = [120, 160]
OTHERS = ["open", "dance please", "what is the weather like today", "tell me a joke", "hello babi", "stop"]
FRAME = 960  # 30 ms of 16 kHz int16, as the microphone gives it
LEAD_S, TAIL_S = 1.0, 1.5
"""Silence around each phrase: openWakeWord's features need about a second of audio on a
fresh connection before it can fire, and decides a few hundred ms after the word."""


CPU = {"s": 0.0, "audio_s": 0.0}
"""Process CPU time spent in `detector.process` (in-process models), and the audio it heard."""


async def detections(detector: WakeDetector, pcm: bytes, *, paced: bool) -> int:
    found = 0
    start = time.monotonic()
    for i in range(0, len(pcm), FRAME):
        pos = (i + FRAME) / 32000
        t0 = time.process_time()
        found += len(await detector.process(pcm[i : i + FRAME], pos))
        if not paced:
            CPU["s"] += time.process_time() - t0
            CPU["audio_s"] += FRAME / 32000
        if paced:
            await asyncio.sleep(max(0.0, start + pos - time.monotonic()))
    if paced:  # the service's answer may still be on its way
        await asyncio.sleep(0.3)
        found += len(await detector.process(bytes(FRAME), len(pcm) / 32000 + 0.03))
    return found


async def score(make: Any, name: str, phrase: str, *, paced: bool) -> dict[str, Any]:
    hits = []
    for voice in VOICES:
        for rate in RATES:
            async with make() as detector:
                clip = make_clip(phrase, voice=voice, rate=rate, lead_s=LEAD_S, tail_s=TAIL_S)
                n = await detections(detector, clip.pcm, paced=paced)
            hits.append({"voice": voice, "rate": rate, "detected": n > 0})
    false = 0
    others = b"".join(make_clip(text, voice=v).pcm for text in OTHERS for v in ("en-us", "en-gb"))
    async with make() as detector:
        false = await detections(detector, others, paced=paced)
    return {
        "model": name,
        "detected": sum(h["detected"] for h in hits),
        "of": len(hits),
        "false_wakes": false,
        "other_utterances": 2 * len(OTHERS),
        "misses": [f"{h['voice']}@{h['rate']}" for h in hits if not h["detected"]],
    }


async def run(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {"micro": [], "wyoming": []}
    for name, (phrase, _) in MODELS.items():
        out["micro"].append(await score(lambda n=name: MicroWakeDetector(n), name, phrase, paced=False))
        print(f"micro {name}: {out['micro'][-1]['detected']}/{out['micro'][-1]['of']}", file=sys.stderr)
    out["micro_cpu_ms_per_audio_s"] = round(1000 * CPU["s"] / CPU["audio_s"], 2)
    if args.no_wyoming:
        return out
    ensure_openwakeword_venv()
    service = openwakeword().start()
    try:
        for phrase, oww in MODELS.values():
            result = await score(
                lambda o=oww: WyomingWakeDetector(service.uri, [o]), oww, phrase, paced=not args.unpaced
            )
            out["wyoming"].append(result)
            print(f"openWakeWord {oww}: {result['detected']}/{result['of']}", file=sys.stderr)
    finally:
        service.stop()
    out["wyoming_paced"] = not args.unpaced
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--no-wyoming", action="store_true", help="only the in-process models")
    parser.add_argument("--unpaced", action="store_true", help="send the Wyoming stream as fast as possible")
    args = parser.parse_args()
    out = asyncio.run(run(args))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{'engine':14} {'model':12} {'heard':>7} {'false wakes':>12}   misses")
    for engine, label in (("micro", "pymicro"), ("wyoming", "openWakeWord")):
        for r in out[engine]:
            print(
                f"{label:14} {r['model']:12} {r['detected']:>3}/{r['of']:<3} {r['false_wakes']:>5}/{r['other_utterances']:<6}"
                f"  {', '.join(r['misses']) or '-'}"
            )
    print(f"pymicro-wakeword CPU: {out['micro_cpu_ms_per_audio_s']} ms per second of audio (one model)")
    if out["wyoming"]:
        print(f"openWakeWord stream paced at real time: {out['wyoming_paced']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
