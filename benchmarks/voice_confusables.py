"""Sink words the recognizer puts where a command word was said, found on the tuning split.

The grammar's sink of common words is where chat decodes to; a sink word that sounds
like a command word ("men" for "dance", "though" for "close", "leave" for "please") steals
commands instead. Two sources, printed together (``babi/voice/words/en.confusable.txt``):

- the per-clip records of tuning runs (``benchmarks/voice.py --split tune --records
  FILE``): every sink word that, put back as a command or filler word, would have made a
  missed command clip its command (tuning split only);
- espeak-ng's phonemes: sink words within one phoneme of a one-word command phrase
  ("seeing", "thing" for "sing"), except the 200 most frequent words, which are whole
  utterances often enough ("what" alone must stay chat, not become "shut").

    python benchmarks/voice_confusables.py /tmp/tune.jsonl [more.jsonl ...]
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from babi.voice.grammar import sink_words
from benchmarks.voice import _matcher


def _phonemes(words: list[str]) -> list[str]:
    out = subprocess.run(
        ["espeak-ng", "-q", "-x", "-v", "en-us"], input="\n".join(words).encode(), capture_output=True, check=True
    ).stdout.decode()
    lines = [re.sub(r"[',%=_:;]", "", line.strip()) for line in out.splitlines() if line.strip()]
    if len(lines) != len(words):
        raise RuntimeError(f"espeak-ng gave {len(lines)} phoneme lines for {len(words)} words")
    return lines


def _distance(a: str, b: str) -> int:
    row = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        prev, row[0] = row[0], i
        for j, cb in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (ca != cb))
    return row[-1]


def sound_alikes(sink: list[str], commands: list[str], keep_top: int = 200) -> set[str]:
    """Sink words within one phoneme of a one-word command phrase."""
    spoken = dict(zip(sink, _phonemes(sink), strict=True))
    found = set()
    for command, phon in zip(commands, _phonemes(commands), strict=True):
        if len(phon) < 3:
            continue
        for rank, word in enumerate(sink):
            if rank >= keep_top and word != command and _distance(phon, spoken[word]) <= 1:
                found.add(word)
    return found


def confusables(paths: list[str]) -> list[str]:
    matcher = _matcher()
    words = {w for p in matcher.phrases for w in p.split()}
    words |= {w for f in (*matcher.fillers.before, *matcher.fillers.after) for w in f.split()}
    sink = set(sink_words("en"))
    found: set[str] = set()
    for path in paths:
        for line in Path(path).read_text().splitlines():
            r = json.loads(line)
            if r["kind"] != "command" or r["got"] == r["expected"] or not r["heard"]:
                continue
            heard = r["heard"][0].split()
            for i, w in enumerate(heard):
                if w in words or w not in sink:
                    continue
                for c in words:
                    intent = matcher.match_whole(" ".join([*heard[:i], c, *heard[i + 1 :]]))
                    if intent.command is not None and intent.command.name == r["expected"]:
                        found.add(w)
                        break
    single = sorted({p for p in matcher.phrases if " " not in p})
    found |= sound_alikes(list(sink_words("en"))[:1200], single)
    return sorted(found)


if __name__ == "__main__":
    print("\n".join(confusables(sys.argv[1:])))
