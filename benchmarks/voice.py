"""Voice benchmark on the corpus (benchmarks/voice_corpus.py): accuracy, wrong motions,
latency, determinism, CPU and memory. Tune on ``--split tune``, report ``--split test``.

Every clip is heard on its own, as ``babi listen clip.wav`` hears it: a fresh front end
(VAD, noise suppression, dither) per clip, so a clip's result does not depend on the
others. Figures:

- command accuracy per condition: the front end decided the clip's command;
- wrong motions: a command clip that fired another moving command, or a chat clip that
  fired any moving command (false stops are counted apart: they move nothing);
- audio wait: how much audio past the true end of speech the decision needed (any pace);
- with ``--paced`` (default through the daemon): end of speech -> decision and -> first
  code on the wire in wall time, the daemon's pipeline driving the emulator process on a
  pseudo-terminal over the real serial transport, for ``--paced-per-cell`` clips per
  command and condition (all commands: ``--paced-per-cell 0``);
- determinism: ``--determinism N`` clips, each heard 10 times in shuffled order, fast
  and paced, must give one result each;
- CPU while speech streams: the paced clips one `babi listen` each (a front end built
  per clip), and the same clips heard end to end as one paced stream (one front end, as
  the daemon's microphone input has); CPU in silence, RSS while recognizing.

    python benchmarks/voice.py --split tune --fast            # accuracy only, both splits cached
    python benchmarks/voice.py --split test --json            # the reported figures
    python benchmarks/voice.py --split test --png docs/img/voice_test.png

``--fast`` hears every clip unpaced with the daemon's recognizers (grammar and free: the
free text is chat's and the second opinion on a command the grammar was unsure of);
``--fast --grammar-only`` uses the grammar recognizer alone, quicker, without the second
opinion. The paced runs use the daemon's own configuration.
"""

from __future__ import annotations

import argparse
import asyncio
import functools
import json
import os
import random
import sys
import tempfile
import time
import wave
from collections import defaultdict
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import voice_corpus
from benchmarks.rss import rss_mb
from benchmarks.voice_corpus import Item

MOVING_EXEMPT = {"stop"}


@dataclass
class Outcome:
    key: str
    kind: str
    text: str
    expected: str | None
    voice: str
    condition: str
    got: str | None = None
    """The command the first utterance of the clip fired (None: chat or nothing)."""
    heard: list[str] = field(default_factory=list)
    margin: float | None = None
    audio_wait_s: float | None = None
    """Audio past the true end of speech consumed before the decision."""
    end_reason: str | None = None
    utterances: int = 0
    decision_latency_s: float | None = None
    first_code_latency_s: float | None = None
    audio_s: float | None = None
    cpu_s: float | None = None
    """Unpaced: the worker process's CPU time while it heard the clip (all its threads)."""

    @property
    def correct(self) -> bool:
        return self.kind == "command" and self.got == self.expected

    @property
    def wrong_motion(self) -> bool:
        if self.got is None or self.got in MOVING_EXEMPT:
            return False
        return self.kind == "chat" or self.got != self.expected

    @property
    def false_stop(self) -> bool:
        return self.got == "stop" and self.expected != "stop"


DECISION_KNOBS = (
    "tolerance_moving",
    "tolerance_still",
    "sink_words",
    "command_weight",
    "free_agreement",
    "cleaned_grammar",
    "negation_sentences",
)
"""The `[voice.decision]` settings the command line can override."""

ASR_KNOBS = (
    "command_end_silence_ms",
    "continued_end_silence_ms",
    "command_stable_ms",
    "max_active",
    "renew_after_s",
    "batch_ms",
)
"""The `[voice.asr]` settings the command line can override: endpointing, the decoder's
search, how often recognizers are renewed, how the recognizers read at the end are fed."""


def _toml_lines(args: argparse.Namespace, names: Iterable[str]) -> str:
    """The settings of `names` given on the command line, as TOML lines."""
    values = {k: getattr(args, k) for k in names if getattr(args, k) is not None}
    return "".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}\n" for k, v in values.items())


def _flag(text: str) -> bool:
    if text not in ("0", "1"):
        raise argparse.ArgumentTypeError(f"0 or 1, got {text!r}")
    return text == "1"


def _voice_config(args: argparse.Namespace, *, grammar_only: bool) -> Any:
    from babi.config import AsrMode, VoiceConfig

    base = VoiceConfig()
    asr = base.asr.model_copy(
        update={
            "mode": AsrMode.GRAMMAR if grammar_only else base.asr.mode,
            **{k: getattr(args, k) for k in ASR_KNOBS if getattr(args, k) is not None},
        }
    )
    decision = base.decision.model_copy(
        update={k: getattr(args, k) for k in DECISION_KNOBS if getattr(args, k) is not None}
    )
    ns = base.noise_suppression if args.noise_suppression is None else args.noise_suppression
    return base.model_copy(update={"asr": asr, "decision": decision, "noise_suppression": ns})


def _matcher() -> Any:
    """The daemon's command list: built-ins plus the built-in plugins' commands."""
    from babi.intents import DEFAULT_COMMANDS, IntentMatcher, merge_commands
    from babi.plugins import PluginManager

    plugins = PluginManager()
    plugins.load_all([], entry_points=True)
    return IntentMatcher(merge_commands(DEFAULT_COMMANDS, plugins.registry.commands), language="en")


def _fill(out: Outcome, item: Item, records: list[Any]) -> Outcome:
    out.utterances = len(records)
    out.heard = [r.text for r in records]
    first = next((r for r in records if r.intent == "command"), records[0] if records else None)
    if first is not None:
        out.got = first.command if first.intent == "command" else None
        out.margin = first.margin
        out.end_reason = first.end_reason
        out.audio_wait_s = first.speech_end_s + first.final_after_ms / 1000 - item.speech_end
    return out


async def _hear_fast(items: list[Item], config: Any, matcher: Any) -> list[Outcome]:
    from babi.voice.asr import Recognizer
    from babi.voice.capture import PcmBufferSource
    from babi.voice.frontend import VoiceFrontEnd

    probe = VoiceFrontEnd(
        PcmBufferSource(b"", realtime=False),
        commands=matcher,
        on_heard=_ignore,
        cleanup=config.cleanup,
        decision=config.decision,
    )
    recognizer = Recognizer(
        config.asr, probe.grammar, alternatives=config.decision.alternatives, cleaned_grammar=probe.cleaned_grammar
    )
    outcomes = []
    async with recognizer:
        for item in items:
            cpu0 = time.process_time()
            out = await _hear_one(item, config, matcher, paced=False, recognizer=recognizer)
            out.cpu_s, out.audio_s = time.process_time() - cpu0, item.duration
            outcomes.append(out)
    return outcomes


async def _hear_one(item: Item, config: Any, matcher: Any, *, paced: bool, recognizer: Any = None) -> Outcome:
    """One clip through a front end of its own, in real time (`paced`) or as fast as it decodes."""
    from babi.voice.capture import PcmBufferSource
    from babi.voice.frontend import VoiceFrontEnd
    from babi.voice.record import record_from

    records: list[Any] = []

    async def on_heard(heard: Any) -> None:
        records.append(record_from(heard, paced=paced))

    front = VoiceFrontEnd(
        PcmBufferSource(item.pcm, realtime=paced),
        config.vad,
        config.asr,
        commands=matcher,
        on_heard=on_heard,
        recognizer=recognizer,
        cleanup=config.cleanup,
        decision=config.decision,
    )
    await front.run()
    return _fill(_outcome(item), item, records)


async def _ignore(_: Any) -> None:
    return None


def _outcome(item: Item) -> Outcome:
    return Outcome(item.key, item.kind, item.text, item.command, item.voice, item.condition)


@functools.cache
def _split_items(split: str) -> list[Item]:
    """Mixing a split takes seconds: once per worker process, not once per chunk."""
    return voice_corpus.items(split, progress=False)


def _fast_worker(payload: tuple[str, list[int], dict[str, Any]]) -> list[dict[str, Any]]:
    split, indices, knobs = payload
    all_items = _split_items(split)
    items = [all_items[i] for i in indices]
    args = argparse.Namespace(**knobs)
    outcomes = asyncio.run(_hear_fast(items, _voice_config(args, grammar_only=args.grammar_only), _matcher()))
    return [asdict(o) for o in outcomes]


def run_fast(split: str, items: list[Item], args: argparse.Namespace, progress: bool) -> list[Outcome]:
    """Every clip through a fresh front end, unpaced, in `args.workers` processes."""
    index = {it.key: i for i, it in enumerate(_split_items(split))}
    indices = [index[it.key] for it in items]
    knobs = {
        k: getattr(args, k)
        for k in (
            *ASR_KNOBS,
            *DECISION_KNOBS,
            "noise_suppression",
            "grammar_only",
        )
    }
    chunks = [indices[i : i + 40] for i in range(0, len(indices), 40)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(indices), desc=f"hearing {split} (fast)", unit="clip", file=sys.stderr)
    outcomes: list[Outcome] = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for rows in pool.map(_fast_worker, [(split, c, knobs) for c in chunks]):
            outcomes += [Outcome(**r) for r in rows]
            if bar is not None:
                bar.update(len(rows))
    if bar is not None:
        bar.close()
    return outcomes


def _write_wav(path: Path, pcm: bytes) -> None:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(pcm)


async def run_paced(
    items: list[Item], args: argparse.Namespace, progress: bool
) -> tuple[list[Outcome], dict[str, Any]]:
    """The clips through the daemon's pipeline, paced in real time, one `babi listen` each:
    the emulator process on a pty is the body (real serial transport)."""
    import signal
    import subprocess

    from babi.config import parse_config
    from babi.daemon import Daemon

    outcomes: list[Outcome] = []
    figures: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        emulator = subprocess.Popen(
            [sys.executable, "-m", "firmware_emulator", "--pty"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert emulator.stdout is not None
        pty = emulator.stdout.readline().strip().removeprefix("pty: ")
        knobs = _toml_lines(args, DECISION_KNOBS)
        asr = _toml_lines(args, ASR_KNOBS)
        ns = f"noise_suppression = {args.noise_suppression}\n" if args.noise_suppression is not None else ""
        config = parse_config(
            f'[transport]\nkind = "serial"\n[transport.serial]\nport = "{pty}"\n'
            '[speech]\nengine = "null"\nrealtime = false\n[audio]\nplayer = "null"\n'
            f'[daemon]\nlog_level = "warning"\n[voice]\nhalf_duplex = false\n{ns}'
            f"[voice.asr]\n{asr}[voice.decision]\n{knobs}",
            base_dir=Path(tmp),
        )
        daemon = Daemon(config, socket=Path(tmp) / "babi.sock")
        await daemon.start()
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(items), desc="hearing (paced, through the daemon)", unit="clip", file=sys.stderr)
        cpu0, audio_s = time.process_time(), 0.0
        try:
            assert daemon.body is not None and await daemon.body.link.wait_connected(10)
            assert daemon.intents is not None
            wav = Path(tmp) / "clip.wav"
            for item in items:
                _write_wav(wav, item.pcm)
                records, _dropped = await _daemon_listen(daemon, config, wav)
                audio_s += item.duration
                out = _outcome(item)
                out.utterances = len(records)
                out.heard = [r["text"] for r in records]
                first = next((r for r in records if r["intent"] == "command"), records[0] if records else None)
                if first is not None:
                    out.got = first["command"] if first["intent"] == "command" else None
                    out.margin = first["margin"]
                    out.end_reason = first["end_reason"]
                    shift = first["speech_end_s"] - item.speech_end
                    out.audio_wait_s = shift + first["final_after_ms"] / 1000
                    timings = first["extra"].get("timings_ms") or {}
                    if timings.get("intent") is not None:
                        out.decision_latency_s = shift + timings["intent"] / 1000
                    if timings.get("first_code") is not None:
                        out.first_code_latency_s = shift + timings["first_code"] / 1000
                outcomes.append(out)
                if bar is not None:
                    bar.update(1)
            figures["cpu_per_audio_s_speech"] = round((time.process_time() - cpu0) / max(audio_s, 1e-9), 4)
            figures["stream"] = await _stream(config, daemon, Path(tmp), items)
            figures["idle"] = await _idle(config, daemon, Path(tmp), args.idle_seconds)
        finally:
            if bar is not None:
                bar.close()
            await daemon.close()
            emulator.send_signal(signal.SIGTERM)
            emulator.wait(10)
    return outcomes, figures


IDLE_SETTLE_S = 5.0
"""Seconds of an idle listen left out of its steady figure: building the recognizers and
the VAD's first look at the room, which a running daemon pays once, not every second."""


async def _daemon_listen(daemon: Any, config: Any, wav: Path) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """`wav` heard in real time through the running daemon's voice path, as `babi listen` sends it."""
    from babi.voice.input import listen_file

    return await listen_file(
        wav,
        config.voice,
        daemon.intents,
        daemon.bus,
        commands=daemon.intents.matcher,
        realtime=True,
        is_speaking=lambda: False,
    )


async def _clocks_after(seconds: float) -> tuple[float, float]:
    """(wall, process CPU) once `seconds` have passed."""
    await asyncio.sleep(seconds)
    return time.perf_counter(), time.process_time()


async def _stream(config: Any, daemon: Any, tmp: Path, items: list[Item]) -> dict[str, Any]:
    """CPU of the whole process per second of the paced clips heard end to end as one
    stream through the daemon path: one front end hears them all, as the daemon's
    microphone input does, where one `babi listen` per clip builds a front end (three
    recognizers, each expanding its graph again) for every clip."""
    wav = tmp / "stream.wav"
    pcm = b"".join(item.pcm for item in items)
    _write_wav(wav, pcm)
    cpu0 = time.process_time()
    records, dropped = await _daemon_listen(daemon, config, wav)
    audio_s = len(pcm) / 32000
    return {
        "audio_s": round(audio_s, 1),
        "cpu_per_audio_s": round((time.process_time() - cpu0) / max(audio_s, 1e-9), 4),
        "utterances": len(records),
        "commands": sum(r["intent"] == "command" for r in records),
        "dropped": dropped,
    }


async def _idle(config: Any, daemon: Any, tmp: Path, seconds: float) -> dict[str, Any]:
    """CPU of the whole process per second of paced silence (a muted microphone) and of
    room noise at -55 dBFS, through the same daemon path: the steady share after the first
    `IDLE_SETTLE_S` seconds (what a daemon left listening costs), and the whole listen with
    its start beside it."""

    out: dict[str, Any] = {}
    rng = np.random.default_rng(7)
    n = int(seconds * 16000)
    for label, pcm in (
        ("silence", bytes(2 * n)),
        ("noise_-55dBFS", (rng.standard_normal(n) * 10 ** (-55 / 20) * 32767).astype("<i2").tobytes()),
    ):
        wav = tmp / f"{label}.wav"
        _write_wav(wav, pcm)
        settled = asyncio.create_task(_clocks_after(IDLE_SETTLE_S))
        cpu0, wall0 = time.process_time(), time.perf_counter()
        try:
            records, dropped = await _daemon_listen(daemon, config, wav)
        finally:
            settled.cancel()
        cpu1, wall1 = time.process_time(), time.perf_counter()
        steady = None
        if settled.done() and not settled.cancelled():
            wall_s, cpu_s = settled.result()
            steady = (cpu1 - cpu_s) / (wall1 - wall_s)
        out[label] = {
            "cpu_share_of_a_core": None if steady is None else round(steady, 4),
            "cpu_share_with_start": round((cpu1 - cpu0) / (wall1 - wall0), 4),
            "utterances": len(records),
            "dropped": dropped,
        }
    return out


def daemon_rss(items: list[Item], args: argparse.Namespace) -> dict[str, Any]:
    """RSS of a daemon process alone (not this one, which holds the whole corpus) while it
    hears `items` one `babi listen --fast` at a time: its VmRSS before the model, with the
    model loaded, after each clip."""
    import subprocess

    with tempfile.TemporaryDirectory() as tmp:
        for i, item in enumerate(items):
            _write_wav(Path(tmp) / f"{i:04d}.wav", item.pcm)
        out = subprocess.run(
            [sys.executable, __file__, "--rss-child", tmp], capture_output=True, text=True, timeout=3600, check=False
        )
    if out.returncode != 0:
        return {"error": out.stderr[-500:]}
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


async def _rss_child(directory: Path) -> dict[str, Any]:
    from babi.config import parse_config
    from babi.daemon import Daemon
    from babi.voice.input import listen_file

    before = rss_mb()
    with tempfile.TemporaryDirectory() as tmp:
        config = parse_config(
            '[transport]\nkind = "emulator"\n[speech]\nengine = "null"\nrealtime = false\n[audio]\nplayer = "null"\n'
            '[daemon]\nlog_level = "warning"\n[voice]\nhalf_duplex = false\n',
            base_dir=Path(tmp),
        )
        daemon = Daemon(config, socket=Path(tmp) / "babi.sock")
        await daemon.start()
        samples: list[float] = []
        loaded = None
        try:
            assert daemon.intents is not None
            for wav in sorted(directory.glob("*.wav")):
                await listen_file(
                    wav,
                    config.voice,
                    daemon.intents,
                    daemon.bus,
                    commands=daemon.matcher,
                    realtime=False,
                    is_speaking=lambda: False,
                )
                if loaded is None:
                    loaded = rss_mb()
                samples.append(rss_mb())
        finally:
            await daemon.close()
    return {
        "before_model": round(before, 1),
        "after_first_clip": round(loaded or 0.0, 1),
        "while_recognizing_p50": round(float(np.median(samples)), 1),
        "while_recognizing_max": round(max(samples), 1),
        "clips": len(samples),
    }


def determinism(items: list[Item], args: argparse.Namespace, runs: int = 10) -> dict[str, Any]:
    """Each clip heard `runs` times in shuffled order, fast (grammar only and both
    recognizers) and paced (both): how many clips gave, within each mode, one decision
    every time (command, margin, how it ended) and one text. The modes differ by design:
    the free recognizer writes chat's text, and its second opinion can make a command."""
    config_both = _voice_config(args, grammar_only=False)
    config_grammar = _voice_config(args, grammar_only=True)
    matcher = _matcher()
    decisions: dict[tuple[str, str], set[tuple[Any, ...]]] = defaultdict(set)
    texts: dict[tuple[str, str], set[tuple[str, ...]]] = defaultdict(set)

    async def go() -> None:
        order = [it for it in items for _ in range(runs)]
        random.Random(1).shuffle(order)
        for mode, config in (("grammar", config_grammar), ("both", config_both)):
            for out in await _hear_fast(order, config, matcher):
                decisions[(out.key, mode)].add((out.got, out.margin, out.end_reason))
                texts[(out.key, mode)].add(tuple(out.heard))
        paced = [it for it in items for _ in range(2)]
        random.Random(2).shuffle(paced)
        for out in await _hear_paced_standalone(paced, config_both, matcher):
            decisions[(out.key, "both")].add((out.got, out.margin, out.end_reason))
            texts[(out.key, "both")].add(tuple(out.heard))

    asyncio.run(go())
    same = sum(len(v) == 1 for v in decisions.values())
    same_text = sum(len(v) == 1 for v in texts.values())
    return {
        "clips": len({key for key, _ in decisions}),
        "clip_modes": len(decisions),
        "runs_fast_per_mode": runs,
        "runs_paced": 2,
        "identical_decisions": same,
        "identical_texts_per_mode": f"{same_text}/{len(texts)}",
        "share": round(same / max(1, len(decisions)), 4),
        "differing": {"/".join(k): sorted(map(str, v)) for k, v in decisions.items() if len(v) > 1},
    }


async def _hear_paced_standalone(items: list[Item], config: Any, matcher: Any) -> list[Outcome]:
    return [await _hear_one(item, config, matcher, paced=True) for item in items]


def _pct(values: Iterable[float | None]) -> dict[str, Any]:
    a = np.array([v for v in values if v is not None], dtype=float) * 1000
    if len(a) == 0:
        return {"n": 0}
    return {
        "n": len(a),
        "p50_ms": round(float(np.percentile(a, 50)), 1),
        "p95_ms": round(float(np.percentile(a, 95)), 1),
        "max_ms": round(float(a.max()), 1),
        "before_end_over_50ms": int((a < -50).sum()),
    }


def summarize(outcomes: list[Outcome]) -> dict[str, Any]:
    by: dict[str, list[Outcome]] = defaultdict(list)
    for o in outcomes:
        by[o.condition].append(o)
    rows = {}
    for cond, group in by.items():
        cmds = [o for o in group if o.kind == "command"]
        chat = [o for o in group if o.kind == "chat"]
        rows[cond] = {
            "command_accuracy": round(sum(o.correct for o in cmds) / max(1, len(cmds)), 4),
            "commands": len(cmds),
            "chat": len(chat),
            "wrong_motions": sum(o.wrong_motion for o in group),
            "false_commands_on_chat": sum(o.wrong_motion for o in chat),
            "false_stops": sum(o.false_stop for o in group),
            "audio_wait_commands": _pct(o.audio_wait_s for o in cmds if o.correct),
            "first_code": _pct(o.first_code_latency_s for o in cmds if o.correct),
        }
    cmds = [o for o in outcomes if o.kind == "command"]
    chat = [o for o in outcomes if o.kind == "chat"]
    wrong = [o for o in outcomes if o.wrong_motion]
    timed = [(o.cpu_s, o.audio_s) for o in outcomes if o.cpu_s is not None and o.audio_s]
    cpu = {"cpu_per_audio_s_unpaced": round(sum(c for c, _ in timed) / sum(a for _, a in timed), 4)} if timed else {}
    return {
        **cpu,
        "clips": len(outcomes),
        "commands": len(cmds),
        "chat": len(chat),
        "command_accuracy": round(sum(o.correct for o in cmds) / max(1, len(cmds)), 4),
        "wrong_motions": len(wrong),
        "wrong_motion_rate": round(len(wrong) / max(1, len(outcomes)), 4),
        "false_commands_on_chat": sum(o.wrong_motion for o in chat),
        "false_stops": sum(o.false_stop for o in outcomes),
        "by_condition": rows,
        "audio_wait_commands": _pct(o.audio_wait_s for o in cmds if o.correct),
        "decision_latency_commands": _pct(o.decision_latency_s for o in cmds if o.correct),
        "first_code_latency_commands": _pct(o.first_code_latency_s for o in cmds if o.correct),
        "wrong_motion_examples": [
            {"text": o.text, "voice": o.voice, "condition": o.condition, "heard": o.heard, "fired": o.got}
            for o in wrong[:40]
        ],
    }


def plot(summary: dict[str, Any], outcomes: list[Outcome], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2))
    conds = list(summary["by_condition"])
    acc = [summary["by_condition"][c]["command_accuracy"] * 100 for c in conds]
    ax1.bar(range(len(conds)), acc, color="#4c72b0")
    for i, c in enumerate(conds):
        wm = summary["by_condition"][c]["wrong_motions"]
        ax1.text(i, acc[i] + 1, f"{acc[i]:.0f}%\n{wm} wrong", ha="center", fontsize=7)
    ax1.set_xticks(range(len(conds)), conds, rotation=30, ha="right", fontsize=8)
    ax1.set_ylim(0, 112)
    ax1.set_ylabel("command accuracy (%)")
    for target, style in ((97, ":"), (95, "--"), (90, "-.")):
        ax1.axhline(target, color="k", ls=style, lw=0.8)
    key = "first_code_latency_s" if any(o.first_code_latency_s is not None for o in outcomes) else "audio_wait_s"
    for cond in conds:
        xs = np.sort(
            [
                getattr(o, key) * 1000
                for o in outcomes
                if o.condition == cond and o.correct and getattr(o, key) is not None
            ]
        )
        if len(xs):
            ax2.plot(xs, np.arange(1, len(xs) + 1) / len(xs), label=cond, lw=1)
    ax2.axvline(300, color="k", ls="--", lw=0.8)
    ax2.set_xlabel(
        "end of speech -> first code (ms)" if key == "first_code_latency_s" else "audio past the end of speech (ms)"
    )
    ax2.set_ylabel("share of recognized commands")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _sample_paced(items: list[Item], per_cell: int) -> list[Item]:
    cmds = [it for it in items if it.kind == "command"]
    if per_cell <= 0:
        return cmds
    cells: dict[tuple[str, str | None], list[Item]] = defaultdict(list)
    for it in cmds:
        cells[(it.condition, it.command)].append(it)
    rng = random.Random(3)
    return [it for cell in cells.values() for it in rng.sample(cell, min(per_cell, len(cell)))]


def print_table(s: dict[str, Any]) -> None:
    print(f"{s['split']} split: {s['clips']} clips ({s['commands']} commands, {s['chat']} chat)")
    print(
        f"command accuracy {s['command_accuracy']:.1%}; wrong motions {s['wrong_motions']} ({s['wrong_motion_rate']:.2%}); "
        f"false commands on chat {s['false_commands_on_chat']} / {s['chat']}; false stops {s['false_stops']}"
    )
    print(
        f"{'condition':<14} {'accuracy':>8} {'wrong':>6} {'chat false':>10} {'stops':>6} {'audio wait p50/p95':>20} {'first code p50/p95':>20}"
    )
    for cond, r in s["by_condition"].items():
        aw, fc = r["audio_wait_commands"], r["first_code"]
        print(
            f"{cond:<14} {r['command_accuracy']:>8.1%} {r['wrong_motions']:>6} {r['false_commands_on_chat']:>10} {r['false_stops']:>6} "
            f"{aw.get('p50_ms', '-'):>9}/{aw.get('p95_ms', '-'):<10} {fc.get('p50_ms', '-'):>9}/{fc.get('p95_ms', '-'):<10}"
        )
    for key in ("audio_wait_commands", "decision_latency_commands", "first_code_latency_commands"):
        print(f"{key}: {s[key]}")
    for key in ("paced", "determinism", "cpu_per_audio_s_speech", "stream", "daemon_rss_mb", "idle"):
        if key in s:
            print(f"{key}: {s[key]}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=["tune", "test"], default="test")
    parser.add_argument("--fast", action="store_true", help="accuracy only: no paced run, no daemon")
    parser.add_argument("--conditions", nargs="+", help='only these conditions ("clean", "white 10 dB", ...)')
    parser.add_argument("--limit", type=int, help="every k-th clip only (quick looks)")
    parser.add_argument(
        "--added",
        nargs="?",
        const="all",
        choices=["all", "pausing"],
        help="only the tuning clips added after the first plan (third and sixth rounds; or only the voices that pause between words)",
    )
    parser.add_argument("--paced-per-cell", type=int, default=2, help="paced clips per command and condition (0: all)")
    parser.add_argument("--determinism", type=int, default=6, help="clips for the determinism check (0: skip)")
    parser.add_argument("--idle-seconds", type=float, default=30.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--records", help="write per-clip outcomes (JSON lines) here")
    parser.add_argument("--png", help="write the accuracy and latency plot here")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--rss-clips", type=int, default=60, help="clips a separate daemon process hears for RSS (0: skip)"
    )
    parser.add_argument("--rss-child", help=argparse.SUPPRESS)
    parser.add_argument("--tolerance-moving", type=float)
    parser.add_argument("--tolerance-still", type=float)
    parser.add_argument("--sink-words", type=int)
    parser.add_argument("--command-weight", type=int)
    parser.add_argument("--free-agreement", type=float)
    parser.add_argument("--cleaned-grammar", type=_flag, metavar="{0,1}")
    parser.add_argument("--negation-sentences", type=_flag, metavar="{0,1}")
    parser.add_argument(
        "--grammar-only",
        action="store_true",
        help="with --fast: the grammar recognizer alone (quicker; no second opinion from the free text)",
    )
    parser.add_argument("--noise-suppression", type=int)
    parser.add_argument("--command-end-silence-ms", type=int)
    parser.add_argument("--continued-end-silence-ms", type=int)
    parser.add_argument("--command-stable-ms", type=int)
    parser.add_argument("--max-active", type=int, help="the decoder's --max-active (the model's own: 3000)")
    parser.add_argument("--renew-after-s", type=float, help="fresh recognizers after this much audio")
    parser.add_argument(
        "--batch-ms", type=int, help="audio sent at a time to the recognizers read at the end (0: every frame)"
    )
    args = parser.parse_args(argv)
    if args.rss_child:
        print(json.dumps(asyncio.run(_rss_child(Path(args.rss_child)))))
        return 0
    progress = not args.no_progress
    voice_corpus.check_disjoint()
    voice_corpus.synthesize_split(args.split, progress=progress)
    items = _split_items(args.split)
    if args.conditions:
        items = [it for it in items if it.condition in args.conditions]
    if args.added:
        items = [it for it in items if voice_corpus.added(it.key)]
        if args.added == "pausing":
            pausing = {v.label for v in voice_corpus.TUNE_PAUSING_VOICES}
            items = [it for it in items if it.voice in pausing]
    if args.limit:
        items = items[:: args.limit]
    t0 = time.perf_counter()
    outcomes = run_fast(args.split, items, args, progress)
    summary: dict[str, Any] = {"split": args.split, **summarize(outcomes)}
    summary["fast_wall_s"] = round(time.perf_counter() - t0, 1)
    if args.records:
        # Written now: the paced part takes as long again, and the unpaced figures stand alone.
        Path(args.records).write_text("".join(json.dumps(asdict(o)) + "\n" for o in outcomes))
    print(json.dumps({"unpaced": summary}), file=sys.stderr, flush=True)
    if not args.fast:
        paced_items = _sample_paced(items, args.paced_per_cell)
        paced, figures = asyncio.run(run_paced(paced_items, args, progress))
        ps = summarize(paced)
        summary["paced"] = {
            "clips": ps["clips"],
            "command_accuracy": ps["command_accuracy"],
            "wrong_motions": ps["wrong_motions"],
            "wrong_motion_examples": ps["wrong_motion_examples"],
            "by_condition": {
                c: {"accuracy": r["command_accuracy"], "first_code": r["first_code"]}
                for c, r in ps["by_condition"].items()
            },
        }
        summary["first_code_latency_commands"] = ps["first_code_latency_commands"]
        summary["decision_latency_commands"] = ps["decision_latency_commands"]
        for c, r in ps["by_condition"].items():
            summary["by_condition"][c]["first_code"] = r["first_code"]
        summary.update(figures)
        if args.rss_clips:
            summary["daemon_rss_mb"] = daemon_rss(random.Random(5).sample(items, min(args.rss_clips, len(items))), args)
        if args.determinism:
            det_items = [it for it in items if it.condition in ("clean", "babble 10 dB")]
            rng = random.Random(4)
            summary["determinism"] = determinism(rng.sample(det_items, min(args.determinism, len(det_items))), args)
        outcomes_for_plot = paced + [o for o in outcomes if o.kind == "command"]
    else:
        outcomes_for_plot = outcomes
    summary["settings"] = {
        k: getattr(args, k)
        for k in (
            "tolerance_moving",
            "tolerance_still",
            "sink_words",
            "free_agreement",
            "cleaned_grammar",
            "negation_sentences",
            "noise_suppression",
            *ASR_KNOBS,
            "grammar_only",
        )
    }
    summary["cores"] = os.cpu_count()
    summary["load_average"] = os.getloadavg()
    if args.records:
        Path(args.records).write_text("".join(json.dumps(asdict(o)) + "\n" for o in outcomes))
    if args.png:
        plot(
            summary,
            outcomes_for_plot if args.fast else paced,
            Path(args.png),
            f"babi voice, {args.split} split (vosk small-en-us-0.15)",
        )
        summary["png"] = args.png
    if args.json:
        print(json.dumps(summary))
    else:
        print_table(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
