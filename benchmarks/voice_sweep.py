"""Decision rules swept offline on the stored decodes of `benchmarks/voice_decodes.py`
(issue 10, second round): the table "Second round" of docs/voice.md.

    python benchmarks/voice_decodes.py --split tune --views grammar grammar_ep grammar_ns commands free_ns
    python benchmarks/voice_sweep.py --split tune

Each rule decides a clip on its first utterance, as benchmarks/voice.py counts it: the
grammar view's first command reading and its margin (`CommandDecider`), then, for a
moving command whose margin fell short, the second opinions (the free text's closeness
and negation, the cleaned grammar's margin). The front end does the same in
`babi.voice.decision`; this is for sweeping its parameters without decoding again.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import voice_decodes

Rule = Callable[[str], str | None]
SECOND_ROUND_VIEWS = ("grammar", "grammar_ep", "grammar_ns", "commands", "free_ns")
THIRD_ROUND_VIEWS = ("grammar", "grammar_ns", "free_ns", "negations", "negations_ns", "neg_small", "neg_small_ns")
STILL = {"stop"}


class Sweep:
    def __init__(self, split: str, names: tuple[str, ...] = SECOND_ROUND_VIEWS) -> None:
        from babi.voice.decision import CommandDecider

        self.matcher = voice_decodes._matcher()
        self.decider = CommandDecider(self.matcher)
        self.views = {v: voice_decodes.load(split, v) for v in names}
        self.keys = [k for k in self.views[names[0]] if all(k in self.views[v] for v in names)]
        self._candidates: dict[tuple[str, str], tuple[str | None, float]] = {}
        self._closest: dict[tuple[str, int], tuple[str | None, float]] = {}

    def expected(self, key: str) -> str | None:
        kind, text, _, _ = key.split("|")
        return self.matcher.match_whole(text).command.name if kind == "command" else None

    def candidate(self, view: str, key: str) -> tuple[str | None, float]:
        if (view, key) not in self._candidates:
            self._candidates[(view, key)] = self._candidate(view, key)
        return self._candidates[(view, key)]

    def _candidate(self, view: str, key: str) -> tuple[str | None, float]:
        from babi.voice.asr import Alternative

        decodes = self.views[view][key]["decodes"]
        if not decodes:
            return None, 0.0
        weighed = self.decider._weigh([Alternative(t, s) for t, s, _ in decodes[0]["nbest"]])
        if weighed is None:
            return None, 0.0
        _, intent, margin = weighed
        return intent.command.name, margin

    def free_text(self, key: str, n: int = 1) -> list[str]:
        decodes = self.views["free_ns"][key]["decodes"]
        return [t for t, _, _ in decodes[0]["nbest"][:n]] if decodes else []

    def closest(self, key: str, n: int = 1) -> tuple[str | None, float]:
        """The command the free text (its `n` best) is closest to, and the ratio, as
        `CommandDecider.agreement` measures it."""
        if (key, n) not in self._closest:
            self._closest[(key, n)] = self._closest_of(key, n)
        return self._closest[(key, n)]

    def _closest_of(self, key: str, n: int) -> tuple[str | None, float]:
        from rapidfuzz import fuzz, process

        best: tuple[str | None, float] = (None, 0.0)
        for text in self.free_text(key, n):
            hit = process.extractOne(text, self.decider._sentences, scorer=fuzz.ratio)
            if hit is not None and hit[1] > best[1]:
                best = (self.decider._names[hit[2]], float(hit[1]))
        return best

    def rule(
        self,
        *,
        margin: float = 2.0,
        still: float = -4.0,
        grammar: str = "grammar",
        free: float | None = 75.0,
        cleaned: str | None = "grammar_ns",
        cleaned_sum: float = 0.0,
        veto: str = "negates",
        n: int = 1,
        both: bool = False,
        sentence_veto: bool = False,
        floor: float | None = None,
    ) -> Rule:
        """`margin`: what a moving command needs alone; `free`: the free text's ratio (None:
        not asked); `cleaned`: the second grammar view (None: not asked) and what the two
        margins must sum to; `veto`: ``negates`` (`IntentMatcher.negates`), ``words``
        (negation words only, bare "not" included) or ``none``; `both`: both second
        opinions must agree; `sentence_veto`: the free text holding a command phrase inside
        a longer sentence is chat (`inside_sentence`); `floor`: no second
        opinion for a margin below it."""
        import re

        words = re.compile(r"\b(don't|dont|do not|not|never)\b")

        def decide(key: str) -> str | None:
            command, m = self.candidate(grammar, key)
            if command is None:
                return None
            if command in STILL:
                return command if m >= still else None
            if m >= margin:
                return command
            if free is None and cleaned is None:
                return None
            text = (self.free_text(key) or [""])[0]
            if (veto == "negates" and self.matcher.negates(text)) or (veto == "words" and words.search(text)):
                return None
            if sentence_veto and self.inside_sentence(text):
                return None
            if floor is not None and m < floor:
                return None
            by_cleaned = by_free = False
            if cleaned is not None:
                other, m2 = self.candidate(cleaned, key)
                by_cleaned = other == command and m + m2 >= cleaned_sum
            if free is not None:
                closest, ratio = self.closest(key, n)
                by_free = closest == command and ratio >= free
            fires = (by_cleaned and by_free) if both else (by_cleaned or by_free)
            return command if fires else None

        return decide

    def inside_sentence(self, text: str) -> bool:
        """Whether `text` holds a command phrase inside a sentence that is not a command
        ("the window is open")."""
        scan = self.matcher._phrase_scan
        if not text or scan is None or self.matcher.match_whole(text).is_command:
            return False
        return scan.search(text) is not None

    def ceiling(self, view: str) -> Rule:
        return lambda key: self.candidate(view, key)[0]

    def ceiling_either(self, *views: str) -> Rule:
        """Right whenever one of `views` has the right command first (an oracle: a bound)."""

        def decide(key: str) -> str | None:
            expected = self.expected(key)
            return expected if any(self.candidate(v, key)[0] == expected for v in views) else None

        return decide

    def evaluate(self, rule: Rule) -> dict[str, Any]:
        per: dict[str, list[int]] = defaultdict(lambda: [0, 0])
        wrong = on_chat = stops = 0
        for key in self.keys:
            expected, condition = self.expected(key), key.split("|")[3]
            got = rule(key)
            if expected is not None:
                per[condition][0] += got == expected
                per[condition][1] += 1
            if got is not None and got != expected:
                if got in STILL:
                    stops += 1
                else:
                    wrong += 1
                    on_chat += expected is None
        hits = sum(a for a, _ in per.values())
        total = sum(b for _, b in per.values())
        return {
            "accuracy": hits / max(1, total),
            "by_condition": {c: a / b for c, (a, b) in sorted(per.items())},
            "wrong_motions": wrong,
            "on_chat": on_chat,
            "false_stops": stops,
        }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=["tune"], default="tune", help="tuning split only")
    args = parser.parse_args(argv)
    sweep = Sweep(args.split)
    ask_none: dict[str, Any] = {"free": None, "cleaned": None}
    rows: list[tuple[str, Rule]] = [
        ("first round: margin >= 1.5", sweep.rule(margin=1.5, **ask_none)),
        ("the same, Kaldi's endpointer on", sweep.rule(margin=1.5, grammar="grammar_ep", **ask_none)),
        *(
            (f"+ free text agrees, ratio >= {r}", sweep.rule(margin=1.5, free=r, cleaned=None, veto="negates"))
            for r in (70, 75, 80)
        ),
        ("+ cleaned grammar, no free text", sweep.rule(margin=1.5, free=None)),
        ("free >= 75 or cleaned grammar, sum >= 0", sweep.rule(margin=1.5)),
        ("the same, margin >= 2 alone", sweep.rule(margin=2.0)),
        ("the same, margins sum >= 1.5", sweep.rule(cleaned_sum=1.5)),
        ("the same, margins sum >= -1.5", sweep.rule(cleaned_sum=-1.5)),
        ("the same, vetoed on negation words only, bare 'not' included", sweep.rule(veto="words")),
        ("the same, free text's 5 best", sweep.rule(n=5)),
        ("the same, commands-only grammar as second view", sweep.rule(cleaned="commands")),
        ("the same, Kaldi's endpointer on", sweep.rule(grammar="grammar_ep")),
        ("ceiling: grammar's first command reading", sweep.ceiling("grammar")),
        ("ceiling: the same, endpointer on", sweep.ceiling("grammar_ep")),
        ("ceiling: cleaned grammar", sweep.ceiling("grammar_ns")),
        ("ceiling: commands-only grammar", sweep.ceiling("commands")),
        ("ceiling: either grammar view right", sweep.ceiling_either("grammar", "grammar_ns")),
    ]
    print(f"{len(sweep.keys)} clips of the {args.split} split with every view stored")
    for name, rule in rows:
        r = sweep.evaluate(rule)
        conditions = "  ".join(f"{c} {100 * v:.0f}" for c, v in r["by_condition"].items())
        print(
            f"{name:52s} {100 * r['accuracy']:5.1f} %  {conditions}  wrong motions {r['wrong_motions']}"
            f" ({r['on_chat']} on chat), false stops {r['false_stops']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
