"""Decode every clip of a split once per recognizer *view* and keep the readings, so
decision rules can be swept offline on the records (issue 10, second round).

A clip is cut into utterances exactly as the front end cuts it (webrtcvad, the
`Segmenter`, the default ``[voice.vad]``, no command early end), the WebRTC cleaner runs
over the whole clip as in the front end, and each utterance's frames are fed to each
view with the front end's dither. A view is a grammar (or the free model) on raw or
cleaned audio; its record per utterance is the n best readings with word times and, for
grammar views, the partial text after every frame.

    python benchmarks/voice_decodes.py --split tune --views grammar grammar_ns free_ns
    python benchmarks/voice_decodes.py --split tune --views commands --limit 2

Records: ``~/.cache/babi/voice-decodes/<split>/<view>-<digest>.jsonl`` (one line per
clip, keyed by the corpus key; ``$BABI_DECODES_DIR`` instead of the cache dir), computed
only for clips missing from the file. The digest covers the model view (`model_view`:
dither and endpointer options), the audio, the n-best size and the grammar's sentences,
so a change to any of them starts a new file. The sweeps of docs/voice.md ("Second
round") read these records (`load`).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import hashlib
import json
import os
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import voice_corpus

FRAME_MS = 30
SMALL_NEGATIONS = ("don't", "do not", "please don't")
"""A smaller set of negations than the default's (third round's sweep)."""
FRAME_BYTES = 16000 * 2 * FRAME_MS // 1000


@dataclass(frozen=True, slots=True)
class View:
    """One way to decode an utterance."""

    name: str
    grammar: str | None
    """Which grammar (`grammars`), None for the free model."""
    audio: str
    """``raw`` (as it came) or ``ns`` (WebRTC noise suppression 4)."""
    alternatives: int = 10
    partials: bool = False
    kaldi_endpointer: bool = False
    """Decode through the first round's model view (dither off, Kaldi's endpointer on)."""


VIEWS = {
    v.name: v
    for v in (
        View("grammar", "default", "raw", partials=True),
        View("grammar_ns", "default", "ns"),
        View("grammar_ep", "default", "raw", kaldi_endpointer=True),
        View("commands", "commands", "raw"),
        View("commands_ns", "commands", "ns"),
        View("free_ns", None, "ns", alternatives=5),
        View("free", None, "raw", alternatives=5),
        View("negations", "negations", "raw", partials=True),
        View("negations_ns", "negations", "ns"),
        View("neg_small", "neg_small", "raw", partials=True),
        View("neg_small_ns", "neg_small", "ns"),
    )
}


def _matcher() -> Any:
    from benchmarks.voice import _matcher as daemon_matcher

    return daemon_matcher()


def model_view(view: View) -> Path:
    """The model directory `view` decodes through (`babi.voice.asr.decoding_dir`)."""
    from babi.voice import asr
    from babi.voice.model import resolve_model_path

    path = resolve_model_path(None, "en")
    if not view.kaldi_endpointer:
        return asr.decoding_dir(path)
    options = asr._VIEW_OPTIONS
    asr._VIEW_OPTIONS = {"mfcc.conf": options["mfcc.conf"]}
    try:
        return asr.decoding_dir(path)
    finally:
        asr._VIEW_OPTIONS = options


@functools.cache
def grammars() -> dict[str, list[str]]:
    """The grammars views decode against: the second round's (command sentences and the
    sink), the command sentences alone, and the third round's default (the negated
    phrases as chat sentences too)."""
    from babi.intents import IntentMatcher
    from babi.voice.grammar import grammar_for

    matcher = _matcher()
    return {
        "default": grammar_for(matcher, 1000, extra=("stop",)),
        "commands": grammar_for(matcher, 0, extra=("stop",)),
        "negations": grammar_for(matcher, 1000, extra=("stop",), negations=True),
        "neg_small": grammar_for(
            IntentMatcher(matcher.commands, "en", replace(matcher.fillers, negations=SMALL_NEGATIONS)),
            1000,
            extra=("stop",),
            negations=True,
        ),
    }


def segments(pcm: bytes) -> tuple[list[dict[str, Any]], bytes]:
    """The utterances the front end would hear in `pcm` (frame indices) and the cleaned audio."""
    from babi.config import CleanupConfig, VadConfig
    from babi.voice.cleanup import AudioCleaner
    from babi.voice.vad import End, Segmenter, Speech, SpeechDetector, Start

    config = VadConfig()
    detector = SpeechDetector(config.aggressiveness, config.frame_ms)
    segmenter: Segmenter[tuple[int, bool]] = Segmenter(config)
    cleaner = AudioCleaner(CleanupConfig(noise_suppression=4))
    cleaned = []
    out: list[dict[str, Any]] = []
    current: list[tuple[int, bool]] | None = None
    n = len(pcm) // FRAME_BYTES
    for i in range(n):
        frame = pcm[i * FRAME_BYTES : (i + 1) * FRAME_BYTES]
        cleaned.append(cleaner.process(frame))
        speech = detector.is_speech(frame)
        decisions = list(segmenter.feed(FRAME_MS, speech, (i, speech)))
        if i == n - 1:
            decisions += segmenter.flush()
        for d in decisions:
            if isinstance(d, Start):
                current = list(d.frames)
            elif isinstance(d, Speech) and current is not None:
                current.append(d.frame)
            elif isinstance(d, End) and current is not None:
                if d.accepted:
                    voiced = [j for j, s in current if s]
                    out.append(
                        {
                            "first": current[0][0],
                            "frames": len(current),
                            "onset": voiced[0] if voiced else current[0][0],
                            "last_speech": voiced[-1] if voiced else current[-1][0],
                            "speech": "".join("1" if s else "0" for _, s in current),
                            "reason": d.reason.value,
                        }
                    )
                current = None
    return out, b"".join(cleaned)


class _Decoder:
    def __init__(self, view: View) -> None:
        import vosk

        from babi.voice.asr import UNK

        self.view = view
        vosk.SetLogLevel(-1)
        model = vosk.Model(str(model_view(view)))
        if view.grammar is None:
            self._make: Callable[[], Any] = lambda: vosk.KaldiRecognizer(model, 16000.0)
        else:
            text = json.dumps([*grammars()[view.grammar], UNK])
            self._make = lambda: vosk.KaldiRecognizer(model, 16000.0, text)

    def decode(self, frames: list[bytes]) -> dict[str, Any]:
        from babi.voice.asr import Dither

        rec = self._make()
        rec.SetMaxAlternatives(self.view.alternatives)
        rec.SetWords(True)
        if self.view.partials:
            rec.SetPartialWords(True)
        dither = Dither()
        head: list[str] = []
        partials: list[list[Any]] = []
        last = None
        for i, frame in enumerate(frames):
            if rec.AcceptWaveform(dither.apply(frame)):
                res = json.loads(rec.Result())
                alts = res.get("alternatives") or [res]
                if alts and alts[0].get("text"):
                    head.append(alts[0]["text"])
                current = ""
                end = None
            elif self.view.partials:
                res = json.loads(rec.PartialResult())
                current = res.get("partial", "")
                words = res.get("partial_result") or []
                end = round(words[-1]["end"], 3) if words else None
            else:
                continue
            text = " ".join(" ".join([*head, current]).split())
            if self.view.partials and (text, end) != last:
                partials.append([i, text, end])
                last = (text, end)
        final = json.loads(rec.FinalResult())
        nbest = []
        for alt in final.get("alternatives") or [final]:
            text = " ".join(" ".join([*head, alt.get("text", "")]).split())
            words = [[w["word"], round(w["start"], 3), round(w["end"], 3)] for w in alt.get("result", [])]
            nbest.append([text, round(float(alt.get("confidence", 0.0)), 4), words])
        out: dict[str, Any] = {"nbest": nbest, "segments": len(head)}
        if self.view.partials:
            out["partials"] = partials
        return out


@functools.cache
def _decoder(name: str) -> _Decoder:
    return _Decoder(VIEWS[name])


@functools.cache
def _items(split: str) -> dict[str, Any]:
    return {it.key: it for it in voice_corpus.items(split, progress=False)}


def _work(payload: tuple[str, list[str], list[str]]) -> list[tuple[str, dict[str, Any]]]:
    split, keys, views = payload
    items = _items(split)
    rows = []
    for key in keys:
        item = items[key]
        utts, cleaned = segments(item.pcm)
        per_view: dict[str, Any] = {}
        for name in views:
            view = VIEWS[name]
            source = item.pcm if view.audio == "raw" else cleaned
            decodes = []
            for u in utts:
                frames = [
                    source[j * FRAME_BYTES : (j + 1) * FRAME_BYTES] for j in range(u["first"], u["first"] + u["frames"])
                ]
                decodes.append(_decoder(name).decode(frames))
            per_view[name] = decodes
        for name in views:
            rows.append((name, {"key": key, "utterances": utts, "decodes": per_view[name]}))
    return rows


def store(split: str) -> Path:
    root = os.environ.get("BABI_DECODES_DIR")
    base = Path(root) if root else Path.home() / ".cache" / "babi" / "voice-decodes"
    path = base / split
    path.mkdir(parents=True, exist_ok=True)
    return path


def _grammar_digest(view: View) -> str:
    words = grammars()[view.grammar] if view.grammar else ["free"]
    model = model_view(view).name
    return hashlib.sha256("\n".join([model, view.audio, str(view.alternatives), *words]).encode()).hexdigest()[:10]


def load(split: str, view: str) -> dict[str, dict[str, Any]]:
    """The stored records of `view` on `split`, by clip key."""
    path = store(split) / f"{view}-{_grammar_digest(VIEWS[view])}.jsonl"
    if not path.exists():
        return {}
    out = {}
    for line in path.read_text().splitlines():
        row = json.loads(line)
        out[row["key"]] = row
    return out


def decode(split: str, views: list[str], keys: list[str], *, workers: int, progress: bool) -> None:
    stored = {v: load(split, v) for v in views}
    missing: dict[str, list[str]] = {v: [k for k in keys if k not in stored[v]] for v in views}
    order = {k: i for i, k in enumerate(keys)}
    todo = sorted({k for ks in missing.values() for k in ks}, key=order.__getitem__)
    if not todo:
        return
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc=f"decoding {split} ({', '.join(views)})", unit="clip", file=sys.stderr)
    chunks = [todo[i : i + 20] for i in range(0, len(todo), 20)]
    with contextlib.ExitStack() as stack:
        files = {
            v: stack.enter_context((store(split) / f"{v}-{_grammar_digest(VIEWS[v])}.jsonl").open("a")) for v in views
        }
        if bar is not None:
            stack.callback(bar.close)
        pool = stack.enter_context(ProcessPoolExecutor(max_workers=workers))
        jobs = [(split, c, [v for v in views if set(c) & set(missing[v])]) for c in chunks]
        for rows in pool.map(_work, jobs):
            for name, row in rows:
                if row["key"] in missing[name]:
                    files[name].write(json.dumps(row) + "\n")
            for f in files.values():
                f.flush()
            if bar is not None:
                bar.update(len({r["key"] for _, r in rows}))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=["tune", "test"], default="tune")
    parser.add_argument("--views", nargs="+", default=["grammar"], choices=sorted(VIEWS))
    parser.add_argument("--limit", type=int, help="every k-th clip only")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    voice_corpus.check_disjoint()
    voice_corpus.synthesize_split(args.split, progress=not args.no_progress)
    keys = list(_items(args.split))
    if args.limit:
        keys = keys[:: args.limit]
    decode(args.split, args.views, keys, workers=args.workers, progress=not args.no_progress)
    for v in args.views:
        print(v, len(load(args.split, v)), "clips stored")
    return 0


if __name__ == "__main__":
    sys.exit(main())
