"""How often to renew the recognizers: RSS and CPU of the daemon's front end per setting.

A vosk recognizer composes its decoding graph lazily and caches what it expanded, so RSS
grows while it decodes; a fresh recognizer starts with an empty cache and expands it
again, which costs CPU. `[voice.asr] renew_after_s` chooses between the two. Each setting
runs in a process of its own that loads the model and hears the same tuning clips (every
k-th of the split, all conditions) as one continuous stream through the daemon's front end
(`babi.voice.input.front_end`), unpaced. It prints, per setting: RSS after the imports,
after the first utterance, p50 / max over the utterances and at the end; CPU per second of
audio (the whole process, all threads); utterances and renewals. Decisions do not depend
on the setting (a fresh recognizer and a used one decode alike, tests/voice/test_asr.py),
so neither does what is heard.

    python benchmarks/voice_renewal.py                       # 0.5, 10, 30 and never (0)
    python benchmarks/voice_renewal.py --renew 0.5 10 --every 12 --png docs/img/voice_renewal.png
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.rss import rss_mb  # noqa: E402


async def _hear(pcm_path: Path, renew_after_s: float) -> dict[str, Any]:
    from babi.config import parse_config
    from babi.intents import DEFAULT_COMMANDS, IntentMatcher
    from babi.voice.asr import Recognizer
    from babi.voice.capture import PcmBufferSource
    from babi.voice.frontend import Heard
    from babi.voice.input import front_end

    pcm = np.load(pcm_path).tobytes()
    audio_s = len(pcm) / 32000
    voice = parse_config(f"[voice.asr]\nrenew_after_s = {renew_after_s}\n", source="--renew").voice
    matcher = IntentMatcher(DEFAULT_COMMANDS, language="en")
    rss_imports = rss_mb()
    samples: list[tuple[float, float]] = []
    built: list[Recognizer] = []
    renewals = 0

    def make_recognizer(*args: Any, **kwargs: Any) -> Recognizer:
        built.append(Recognizer(*args, **kwargs))
        return built[-1]

    async def on_heard(h: Heard) -> None:
        nonlocal renewals
        renewals = built[-1].renewals if built else 0
        samples.append((round(h.pos_final, 1), round(rss_mb(), 1)))
        if len(samples) % 25 == 0:
            print(
                f"  {renew_after_s:g}: {len(samples)} utterances, {h.pos_final:.0f} of {audio_s:.0f} s", file=sys.stderr
            )

    front = front_end(PcmBufferSource(pcm, realtime=False), voice, matcher, on_heard, lambda: False, make_recognizer)
    cpu0 = time.process_time()
    await front.run()
    cpu = time.process_time() - cpu0
    rss = [r for _, r in samples]
    return {
        "renew_after_s": renew_after_s,
        "audio_s": round(audio_s, 1),
        "cpu_per_audio_s": round(cpu / audio_s, 3),
        "rss_mb": {
            "imports": round(rss_imports, 1),
            "first_utterance": rss[0] if rss else None,
            "p50": float(np.median(rss)) if rss else None,
            "max": max(rss, default=None),
            "end": round(rss_mb(), 1),
        },
        "utterances": len(samples),
        "renewals": renewals,
        "samples": samples,
    }


def _stream(every: int) -> np.ndarray:
    """Every `every`-th clip of the tuning split, end to end (int16)."""
    from benchmarks import voice_corpus

    voice_corpus.synthesize_split("tune", progress=True)
    items = voice_corpus.items("tune", progress=False)[::every]
    return np.concatenate([np.frombuffer(it.pcm, dtype="<i2") for it in items])


def plot(results: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for r in results:
        xs, ys = zip(*r["samples"], strict=True) if r["samples"] else ((), ())
        label = f"renew_after_s = {r['renew_after_s']:g}" if r["renew_after_s"] else "never (0)"
        ax.plot(xs, ys, lw=1.2, label=f"{label}: {r['cpu_per_audio_s']:.2f} s CPU per s")
    ax.set_xlabel("audio heard (s)")
    ax.set_ylabel("RSS after each utterance (MB)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("babi voice front end: renewing the recognizers (tuning clips, one stream)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--renew", type=float, nargs="+", default=[0.5, 10.0, 30.0, 0.0])
    parser.add_argument("--every", type=int, default=12, help="every k-th clip of the tuning split")
    parser.add_argument("--png", help="write RSS over the stream per setting here")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", nargs=2, metavar=("PCM", "RENEW"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(asyncio.run(_hear(Path(args.child[0]), float(args.child[1])))))
        return 0
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        pcm_path = Path(tmp) / "stream.npy"
        np.save(pcm_path, _stream(args.every))
        for renew in args.renew:
            print(f"renew_after_s = {renew:g}: hearing the stream in a process of its own", file=sys.stderr)
            out = subprocess.run(
                [sys.executable, __file__, "--child", str(pcm_path), str(renew)],
                stdout=subprocess.PIPE,
                text=True,
                check=True,
            )
            results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    if args.png:
        plot(results, Path(args.png))
    if args.json:
        print(json.dumps([{k: v for k, v in r.items() if k != "samples"} for r in results]))
        return 0
    print(
        f"{'renew_after_s':>13} {'CPU per s':>9} {'RSS: imports':>12} {'first':>6} {'p50':>6} {'max':>6} {'end':>6} {'utterances':>10} {'renewals':>8}"
    )
    for r in results:
        m = r["rss_mb"]
        print(
            f"{r['renew_after_s']:>13g} {r['cpu_per_audio_s']:>9.3f} {m['imports']:>12.0f} {m['first_utterance']:>6.0f} "
            f"{m['p50']:>6.0f} {m['max']:>6.0f} {m['end']:>6.0f} {r['utterances']:>10} {r['renewals']!s:>8}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
