"""Voice front end benchmark: accuracy, latency, real-time factor, idle CPU, memory.

Speech is synthesized with espeak-ng (3 voices), framed by silence, mixed with white
noise at set SNRs and streamed through the real VoiceFrontEnd (webrtcvad + vosk with
the real model) as one continuous, real-time paced audio stream. Because the clips are
built here, the end of each utterance's speech is known to the sample, and
"end of speech -> final text" is measured against it in loop time.

    python benchmarks/voice.py                 # ~5 min, prints a table, writes a PNG
    python benchmarks/voice.py --json          # one JSON object on stdout
    python benchmarks/voice.py --quick         # a 20-utterance subset

Hook for the daemon: `measure(clips, on_heard=...)` calls ``on_heard(heard, clip)`` for
each utterance; whatever dict it returns is merged into that utterance's record, and
numeric keys starting with ``t_`` are summarized as latencies from end of speech
(e.g. return ``{"t_first_code": loop_time}`` to get the "-> first code" column).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import resource
import sys
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from babi.intents import command_phrases
from babi.voice.asr import AsrConfig, Recognizer
from babi.voice.capture import PcmBufferSource
from babi.voice.capture.source import AudioFrame, float_to_pcm16
from babi.voice.cleanup import CleanupConfig
from babi.voice.frontend import Heard, VoiceFrontEnd
from babi.voice.vad import VadConfig
from tests.support.clips import Clip, make_clip, silence

COMMANDS = ["open", "close", "come on", "dance", "sing"]
CHAT = [
    "can I chat with you",
    "are you happy",
    "what is Newton's first law",
    "tell me a joke",
    "how long should I boil an egg",
    "what time is it now",
    "I had a really nice day today",
]
VOICES = [("en-us", 160), ("en-gb", 170), ("en+f3", 140)]
SNRS: list[float | None] = [None, 20.0, 10.0]
GAP_S = 0.4
"""Silence between clips, on top of each clip's own 0.5 s lead and 1.0 s tail."""

HeardHook = Callable[[Heard, "Clip"], Awaitable[dict[str, Any] | None]]


@dataclass
class Result:
    kind: str
    """``command`` or ``chat``."""
    text: str
    voice: str
    snr_db: float | None
    heard: list[str] = field(default_factory=list)
    latency_s: float | None = None
    """End of speech -> final text of the first utterance heard in this clip (paced runs)."""
    audio_wait_s: float | None = None
    """Audio past the end of speech consumed before the text was final (any pace)."""
    early_commit: bool = False
    mode: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def correct(self) -> bool:
        return any(_contains(h, self.text) for h in self.heard)

    @property
    def false_command(self) -> bool:
        return any(_contains(h, c) for h in self.heard for c in command_phrases())


def _contains(text: str, phrase: str) -> bool:
    return f" {phrase} " in f" {text} "


def corpus(
    quick: bool = False, snrs: list[float | None] | None = None, noise_seeds: int = 1
) -> list[tuple[float | None, list[tuple[str, Clip]]]]:
    """Clean clips, grouped by the SNR their stream will be mixed at; each noisy SNR
    `noise_seeds` times (the stream's seed is its group's index, so each gets other noise)."""
    commands, chat, voices = COMMANDS, CHAT, VOICES
    if quick:
        chat, voices = CHAT[:3], VOICES[:2]
    if snrs is None:
        snrs = [None, 10.0] if quick else SNRS
    snrs = [snr for snr in snrs for _ in range(1 if snr is None else noise_seeds)]
    clean = {
        (kind, text, voice): make_clip(text, voice=voice, rate=rate)
        for voice, rate in voices
        for kind, texts in (("command", commands), ("chat", chat))
        for text in texts
    }
    return [(snr, [(kind, clip) for (kind, _, _), clip in clean.items()]) for snr in snrs]


def make_stream(
    items: list[tuple[str, Clip]], snr_db: float | None, seed: int = 0
) -> tuple[bytes, list[tuple[float, float, float]]]:
    """The clips back to back, with white noise over the whole stream at `snr_db`.

    The noise runs continuously, as a room's does: webrtcvad adapts its noise floor
    while it hears non-speech, and noise that starts abruptly after digital silence
    is called speech for seconds (see docs/voice.md).
    """
    gap = np.zeros(int(GAP_S * 16000), np.float32)
    parts: list[np.ndarray] = []
    spans: list[tuple[float, float, float]] = []
    pos = 0
    speech_power = []
    for _, clip in items:
        x = clip.samples()
        a, b = int(clip.speech_start * 16000), int(clip.speech_end * 16000)
        speech_power.append(float(np.mean(x[a:b] ** 2)))
        spans.append((pos / 16000, (pos + b) / 16000, (pos + len(x)) / 16000))
        parts += [x, gap]
        pos += len(x) + len(gap)
    stream = np.concatenate(parts)
    if snr_db is not None:
        noise_rms = float(np.sqrt(np.mean(speech_power))) / 10 ** (snr_db / 20)
        stream = stream + np.random.default_rng(seed).standard_normal(len(stream)).astype(np.float32) * noise_rms
    return float_to_pcm16(stream), spans


class _StampedSource(PcmBufferSource):
    """A paced buffer that remembers when stream position 0 was, in loop time."""

    t0: float | None = None

    async def __aiter__(self) -> AsyncIterator[AudioFrame]:
        async for frame in super().__aiter__():
            if self.t0 is None:
                self.t0 = frame.t - frame.pos
            yield frame


async def measure(
    items: list[tuple[str, Clip]],
    *,
    snr_db: float | None = None,
    on_heard: HeardHook | None = None,
    realtime: bool = True,
    recognizer: Recognizer | None = None,
    vad: VadConfig | None = None,
    asr: AsrConfig | None = None,
    progress: bool = True,
    seed: int = 0,
    cleanup: CleanupConfig | None = None,
) -> tuple[list[Result], dict[str, float]]:
    """Stream the clips back to back through one VoiceFrontEnd; one Result per clip."""
    pcm, spans = make_stream(items, snr_db, seed)
    results = [Result(kind, clip.text, clip.voice, snr_db) for kind, clip in items]
    source = _StampedSource(pcm, realtime=realtime)

    bar = None
    if progress:
        from tqdm import tqdm

        label = "clean" if snr_db is None else f"{snr_db:g} dB SNR"
        bar = tqdm(total=len(items), desc=label, unit="clip", file=sys.stderr)

    done = 0

    def advance(pos: float) -> None:
        nonlocal done
        while done < len(spans) and spans[done][2] <= pos:
            done += 1
            if bar is not None:
                bar.update(1)

    async def handle(heard: Heard) -> None:
        advance(heard.pos_final)
        index = next((i for i, (a, _, e) in enumerate(spans) if a <= heard.pos_speech_end <= e + GAP_S), None)
        if index is None:
            return
        res = results[index]
        res.heard.append(heard.text)
        if res.latency_s is None:
            assert source.t0 is not None
            true_end = source.t0 + spans[index][1]
            res.latency_s = heard.t_final - true_end if realtime else None
            res.audio_wait_s = heard.pos_final - spans[index][1]
            res.early_commit = heard.early_commit
            res.mode = heard.mode.value
            if on_heard is not None:
                extra = await on_heard(heard, items[index][1]) or {}
                for key, value in extra.items():
                    if key.startswith("t_") and isinstance(value, (int, float)) and realtime:
                        res.extra[key.removeprefix("t_") + "_latency_s"] = value - true_end
                    else:
                        res.extra[key] = value

    rec_audio0 = recognizer.stats.audio_s if recognizer is not None else 0.0
    rec_busy0 = recognizer.stats.busy_s if recognizer is not None else 0.0
    cpu0 = time.process_time()
    wall0 = time.perf_counter()
    front = VoiceFrontEnd(
        source, vad, asr, commands=command_phrases(), on_heard=handle, recognizer=recognizer, cleanup=cleanup
    )
    await front.run()
    advance(float("inf"))
    if bar is not None:
        bar.close()
    audio_s = len(pcm) / 32000
    rec = recognizer.stats if recognizer is not None else None
    figures = {
        "audio_s": audio_s,
        "wall_s": time.perf_counter() - wall0,
        "cpu_s": time.process_time() - cpu0,
        "recognized_audio_s": rec.audio_s - rec_audio0 if rec else float("nan"),
        "asr_busy_s": rec.busy_s - rec_busy0 if rec else float("nan"),
        "speech_frames": front.stats.speech_frames,
        "frames": front.stats.frames,
    }
    return results, figures


async def idle_cpu(
    recognizer: Recognizer, seconds: float = 60.0, cleanup: CleanupConfig | None = None, vad: VadConfig | None = None
) -> dict[str, float]:
    """CPU per audio second on silence and on low noise (recognition must stay off)."""
    out: dict[str, float] = {}
    for label, noise_dbfs in (("silence", None), ("noise_-50dBFS", -50.0)):
        source = PcmBufferSource(silence(seconds, noise_dbfs=noise_dbfs, seed=7), realtime=False)
        fed_before = recognizer.stats.audio_s

        async def ignore(_: Heard) -> None:
            return None

        front = VoiceFrontEnd(source, vad, on_heard=ignore, recognizer=recognizer, cleanup=cleanup)
        cpu0 = time.process_time()
        await front.run()
        cpu = time.process_time() - cpu0
        out[f"{label}_cpu_per_audio_s"] = cpu / seconds
        out[f"{label}_recognized_s"] = recognizer.stats.audio_s - fed_before
        out[f"{label}_utterances"] = front.stats.utterances
    return out


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def percentiles(values: list[float]) -> dict[str, float | int | None]:
    if not values:
        return {"n": 0, "p50_ms": None, "p95_ms": None, "max_ms": None}
    a = np.array(values) * 1000
    return {
        "n": len(values),
        "p50_ms": round(float(np.percentile(a, 50)), 1),
        "p95_ms": round(float(np.percentile(a, 95)), 1),
        "max_ms": round(float(a.max()), 1),
    }


def summarize(results: list[Result], figures: dict[str, float]) -> dict[str, Any]:
    commands = [r for r in results if r.kind == "command"]
    chat = [r for r in results if r.kind == "chat"]
    by_snr: dict[str, dict[str, float]] = {}
    for snr in sorted({r.snr_db for r in results}, key=lambda s: -1 if s is None else -s):
        label = "clean" if snr is None else f"{snr:g}dB"
        cmd = [r for r in commands if r.snr_db == snr]
        cht = [r for r in chat if r.snr_db == snr]
        by_snr[label] = {
            "command_accuracy": round(sum(r.correct for r in cmd) / max(1, len(cmd)), 3),
            "chat_false_command_rate": round(sum(r.false_command for r in cht) / max(1, len(cht)), 3),
        }
    latency = {
        "command": percentiles([r.latency_s for r in commands if r.latency_s is not None and r.correct]),
        "command_early_commit": percentiles(
            [r.latency_s for r in commands if r.latency_s is not None and r.early_commit]
        ),
        "chat": percentiles([r.latency_s for r in chat if r.latency_s is not None]),
        "command_audio_wait": percentiles(
            [r.audio_wait_s for r in commands if r.audio_wait_s is not None and r.correct]
        ),
        "command_early_commit_audio_wait": percentiles(
            [r.audio_wait_s for r in commands if r.audio_wait_s is not None and r.early_commit]
        ),
    }
    extra_keys = sorted({k for r in results for k in r.extra if k.endswith("_latency_s")})
    for key in extra_keys:
        latency[key.removesuffix("_latency_s")] = percentiles(
            [r.extra[key] for r in results if isinstance(r.extra.get(key), (int, float))]
        )
    return {
        "utterances": len(results),
        "commands": len(commands),
        "chat": len(chat),
        "command_accuracy": round(sum(r.correct for r in commands) / max(1, len(commands)), 3),
        "command_early_commit_share": round(sum(r.early_commit for r in commands) / max(1, len(commands)), 3),
        "chat_false_commands": sum(r.false_command for r in chat),
        "chat_false_command_rate": round(sum(r.false_command for r in chat) / max(1, len(chat)), 3),
        "chat_missed": sum(not r.heard for r in chat),
        "by_snr": by_snr,
        "end_of_speech_to_final_text": latency,
        "rtf_asr": round(figures["asr_busy_s"] / max(1e-9, figures["recognized_audio_s"]), 4),
        "rtf_process": round(figures["cpu_s"] / figures["audio_s"], 4),
        "recognized_share_of_audio": round(figures["recognized_audio_s"] / figures["audio_s"], 3),
        "audio_s": round(figures["audio_s"], 1),
        "wall_s": round(figures["wall_s"], 1),
    }


def plot(results: list[Result], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    groups = {
        "command, early commit": [r.latency_s for r in results if r.kind == "command" and r.early_commit],
        "command, end of silence": [
            r.latency_s for r in results if r.kind == "command" and not r.early_commit and r.latency_s is not None
        ],
        "chat": [r.latency_s for r in results if r.kind == "chat" and r.latency_s is not None],
    }
    bins = np.linspace(0, 1.0, 41)
    for label, values in groups.items():
        if values:
            ms = np.array(values)
            ax1.hist(np.clip(ms, 0, 1.0), bins=bins, alpha=0.6, label=f"{label} (n={len(ms)})")
            xs = np.sort(ms) * 1000
            ax2.plot(xs, np.arange(1, len(xs) + 1) / len(xs), label=label)
    ax1.axvline(0.3, color="k", ls="--", lw=1, label="300 ms target")
    ax1.set_xlabel("end of speech -> final text (s)")
    ax1.set_ylabel("utterances")
    ax1.legend(fontsize=8)
    ax2.axvline(300, color="k", ls="--", lw=1)
    ax2.set_xlabel("end of speech -> final text (ms)")
    ax2.set_ylabel("cumulative share")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.suptitle("babi voice front end: webrtcvad + vosk small-en-us-0.15, espeak-ng speech, real-time paced")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


async def run(args: argparse.Namespace, on_heard: HeardHook | None = None) -> dict[str, Any]:
    rss_before = rss_mb()
    phrases = list(command_phrases())
    asr = AsrConfig(
        early_commit_ms=args.early_commit_ms,
        early_commit_silence_ms=args.early_commit_silence_ms,
        command_end_silence_ms=args.command_end_silence_ms,
        renew_after_s=args.renew_after_s,
    )
    cleanup = CleanupConfig(args.noise_suppression, args.auto_gain_dbfs)
    vad = VadConfig(end_silence_ms=args.end_silence_ms)
    recognizer = Recognizer(asr, phrases)
    async with recognizer:
        rss_loaded = rss_mb()
        snrs = None if args.snr is None else [None if v == "clean" else float(v) for v in args.snr]
        groups = corpus(args.quick, snrs, args.noise_seeds)
        print(f"synthesized {sum(len(g) for _, g in groups)} utterances", file=sys.stderr)
        rss_corpus = rss_mb()
        results: list[Result] = []
        figures: dict[str, float] = {}
        rss_groups: list[float] = []
        for seed, (snr, items) in enumerate(groups):
            got, figs = await measure(
                items,
                snr_db=snr,
                on_heard=on_heard,
                realtime=not args.fast,
                recognizer=recognizer,
                vad=vad,
                asr=asr,
                progress=not args.no_progress,
                seed=seed,
                cleanup=cleanup,
            )
            results += got
            rss_groups.append(round(rss_mb(), 1))
            for key, value in figs.items():
                figures[key] = figures.get(key, 0.0) + value
        summary = summarize(results, figures)
        summary["idle"] = await idle_cpu(recognizer, args.idle_seconds, cleanup, vad)
        summary["settings"] = {
            "noise_suppression": cleanup.noise_suppression,
            "auto_gain_dbfs": cleanup.auto_gain_dbfs,
            "end_silence_ms": vad.end_silence_ms,
            "early_commit_ms": asr.early_commit_ms,
            "early_commit_silence_ms": asr.early_commit_silence_ms,
            "command_end_silence_ms": asr.command_end_silence_ms,
            "renew_after_s": asr.renew_after_s,
        }
        summary["recognizer_renewals"] = recognizer.renewals
        summary["rss_mb"] = {
            "before_model": round(rss_before, 1),
            "model_loaded": round(rss_loaded, 1),
            "corpus_built": round(rss_corpus, 1),
            "end": round(rss_mb(), 1),
            "after_each_stream": rss_groups,
        }
    summary["cores"] = os.cpu_count()
    if not args.fast:
        plot(results, Path(args.png))
        summary["png"] = str(args.png)
    if args.records:
        Path(args.records).write_text("\n".join(json.dumps(asdict(r)) for r in results) + "\n")
    return summary


def print_table(s: dict[str, Any]) -> None:
    print(
        f"utterances: {s['utterances']} ({s['commands']} commands, {s['chat']} chat), "
        f"{s['audio_s']} s of audio in {s['wall_s']} s"
    )
    print(f"command accuracy: {s['command_accuracy']:.1%} (early commit on {s['command_early_commit_share']:.1%})")
    print(
        f"false commands on chat: {s['chat_false_commands']} / {s['chat']} ({s['chat_false_command_rate']:.1%}); "
        f"chat heard as nothing: {s['chat_missed']}"
    )
    for label, row in s["by_snr"].items():
        print(
            f"  {label:>6}: command accuracy {row['command_accuracy']:.1%}, "
            f"chat false commands {row['chat_false_command_rate']:.1%}"
        )
    print("end of speech -> final text:")
    for label, p in s["end_of_speech_to_final_text"].items():
        print(f"  {label:<22} n={p['n']:<4} p50 {p['p50_ms']} ms  p95 {p['p95_ms']} ms  max {p['max_ms']} ms")
    print(
        f"real-time factor: vosk {s['rtf_asr']} (CPU s per recognized audio s), whole process {s['rtf_process']}; "
        f"recognizer saw {s['recognized_share_of_audio']:.1%} of the audio"
    )
    idle = s["idle"]
    print(
        f"idle: silence {idle['silence_cpu_per_audio_s'] * 1000:.2f} ms CPU per audio s "
        f"({idle['silence_recognized_s']:.2f} s recognized), noise -50 dBFS "
        f"{idle['noise_-50dBFS_cpu_per_audio_s'] * 1000:.2f} ms per audio s "
        f"({idle['noise_-50dBFS_recognized_s']:.2f} s recognized, {idle['noise_-50dBFS_utterances']} utterances)"
    )
    r = s["rss_mb"]
    print(
        f"RSS: {r['before_model']} MB before the model, {r['model_loaded']} MB loaded, {r['corpus_built']} MB with "
        f"the benchmark's clips, {r['end']} MB at the end (after each stream: {r['after_each_stream']})"
    )
    if "png" in s:
        print(f"latency plot: {s['png']}")


async def run_with_daemon(args: argparse.Namespace) -> dict[str, Any]:
    """The same corpus through the real daemon pipeline, the body being the emulator process
    on a pseudo-terminal: adds end of speech -> intent and -> first code on the wire."""
    import signal
    import subprocess
    import tempfile

    from babi.config import parse_config
    from babi.daemon import Daemon
    from babi.voice.input import hear

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "frames.jsonl"
        emulator = subprocess.Popen(
            [sys.executable, "-m", "firmware_emulator", "--pty", "--log", str(log)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert emulator.stdout is not None
        pty = emulator.stdout.readline().strip().removeprefix("pty: ")
        config = parse_config(
            f'[transport]\nkind = "serial"\n[transport.serial]\nport = "{pty}"\n'
            '[speech]\nengine = "null"\nrealtime = false\n[audio]\nplayer = "null"\n'
            '[daemon]\nlog_level = "warning"\n[voice]\nhalf_duplex = false\n',
            base_dir=Path(tmp),
        )
        daemon = Daemon(config, socket=Path(tmp) / "babi.sock")
        await daemon.start()
        try:
            assert daemon.body is not None and await daemon.body.link.wait_connected(10)

            async def on_heard(heard: Heard, clip: Clip) -> dict[str, Any]:
                assert daemon.intents is not None
                record = await hear(heard, daemon.intents, daemon.bus, paced=True)
                extra = record["extra"]
                timings = extra.get("timings_ms") or {}
                out: dict[str, Any] = {"intent": extra["intent"], "command": extra["command"]}
                for key in ("intent", "first_code"):
                    if timings.get(key) is not None:
                        out[f"t_{key}"] = heard.t_speech_end + timings[key] / 1000
                return out

            summary = await run(args, on_heard)
        finally:
            await daemon.close()
            emulator.send_signal(signal.SIGTERM)
            emulator.wait(10)
    summary["body"] = "emulator process on a pty, real serial transport, the daemon's own pipeline"
    return summary


def main(argv: list[str] | None = None, on_heard: HeardHook | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="a small subset")
    parser.add_argument("--fast", action="store_true", help="unpaced: accuracy only, no latency")
    parser.add_argument("--idle-seconds", type=float, default=60.0)
    parser.add_argument("--png", default="docs/img/voice_latency.png")
    parser.add_argument("--records", help="write per-utterance records (JSON lines) here")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--no-daemon", action="store_true", help="the front end alone (no intent / first-code columns, no emulator)"
    )
    parser.add_argument("--snr", nargs="+", metavar="DB", help='SNRs to run ("clean" or dB; default: clean 20 10)')
    parser.add_argument(
        "--noise-seeds",
        type=int,
        default=1,
        help="run each noisy SNR this many times, each with other noise (tighter accuracy figures)",
    )
    parser.add_argument(
        "--noise-suppression",
        type=int,
        default=CleanupConfig().noise_suppression,
        help="WebRTC noise suppression 0 (off) .. 4 before VAD and ASR",
    )
    parser.add_argument(
        "--auto-gain-dbfs",
        type=int,
        default=CleanupConfig().auto_gain_dbfs,
        help="WebRTC automatic gain target, dB below full scale (0: off)",
    )
    parser.add_argument("--end-silence-ms", type=int, default=VadConfig().end_silence_ms)
    parser.add_argument(
        "--renew-after-s",
        type=float,
        default=AsrConfig().renew_after_s,
        help="fresh KaldiRecognizers after this much decoded audio (0: never)",
    )
    parser.add_argument("--command-end-silence-ms", type=int, default=AsrConfig().command_end_silence_ms)
    parser.add_argument("--early-commit-ms", type=int, default=AsrConfig().early_commit_ms)
    parser.add_argument("--early-commit-silence-ms", type=int, default=AsrConfig().early_commit_silence_ms)
    args = parser.parse_args(argv)
    if args.no_daemon or on_heard is not None or args.fast:
        summary = asyncio.run(run(args, on_heard))
    else:
        summary = asyncio.run(run_with_daemon(args))
    if args.json:
        print(json.dumps(summary))
    else:
        print_table(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
