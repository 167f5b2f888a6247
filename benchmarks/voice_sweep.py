"""Decision rules swept offline on the stored decodes of `benchmarks/voice_decodes.py`
(issue 10, second round): the table "Second round" of docs/voice.md.

    python benchmarks/voice_decodes.py --split tune --views grammar grammar_ep grammar_ns commands free_ns
    python benchmarks/voice_sweep.py --split tune --round 2
    python benchmarks/voice_decodes.py --split tune --views grammar grammar_ns free_ns negations negations_ns neg_small neg_small_ns
    python benchmarks/voice_sweep.py --split tune            # the third round's table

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


def combiner(sweep: Sweep, grammar: str, cleaned: str, threshold: float) -> Rule:
    """A learned second opinion: logistic regression over the grammar margin, the cleaned
    margin (and whether the cleaned view ranks the same command first, or another), and
    the free text's ratio, fitted on the moving commands whose margin fell short; each
    voice's clips are decided by a model fitted without that voice (leave one voice out),
    so the figure is what it does on voices it never saw."""
    import numpy as np
    from scipy.optimize import minimize

    rows: list[tuple[str, list[float], float, str]] = []
    for key in sweep.keys:
        command, m = sweep.candidate(grammar, key)
        if command is None or command in STILL or m >= 2.0:
            continue
        if sweep.matcher.negates((sweep.free_text(key) or [""])[0]):
            continue
        other, m2 = sweep.candidate(cleaned, key)
        closest, ratio = sweep.closest(key)
        same = other == command
        x = [
            max(min(m, 2.0), -15.0) / 5,
            max(min(m2, 10.0), -15.0) / 5 if same else 0.0,
            float(same),
            float(other is not None and not same),
            (ratio if closest == command else 0.0) / 100,
        ]
        rows.append((key, x, float(command == sweep.expected(key)), key.split("|")[2]))

    def fit(picked: list[int]) -> Any:
        x = np.array([rows[i][1] + [1.0] for i in picked])
        y = np.array([rows[i][2] for i in picked])

        def loss(w: Any) -> float:
            p = 1 / (1 + np.exp(-(x @ w)))
            return float(-np.mean(y * np.log(p + 1e-9) + (1 - y) * np.log(1 - p + 1e-9)) + 1e-3 * np.sum(w[:-1] ** 2))

        return minimize(loss, np.zeros(x.shape[1]), method="L-BFGS-B").x

    probability: dict[str, float] = {}
    for voice in sorted({r[3] for r in rows}):
        w = fit([i for i, r in enumerate(rows) if r[3] != voice])
        for key, x, _, v in rows:
            if v == voice:
                probability[key] = float(1 / (1 + np.exp(-(np.dot(w[:-1], x) + w[-1]))))

    def decide(key: str) -> str | None:
        command, m = sweep.candidate(grammar, key)
        if command is None:
            return None
        if command in STILL:
            return command if m >= -4.0 else None
        return command if m >= 2.0 or probability.get(key, 0.0) >= threshold else None

    return decide


def third_round(split: str) -> int:
    """The third round's table: the grammar with negated phrases, stricter and learned
    second opinions, on the first plan's clips, on the clips added this round (five voices
    the second round never tuned on, 24 negations and near-misses) and on all."""
    from benchmarks import voice_corpus

    sweep = Sweep(split, THIRD_ROUND_VIEWS)
    every = list(sweep.keys)
    added = [k for k in every if voice_corpus.added(k)]
    first = [k for k in every if k not in set(added)]
    rows: list[tuple[str, Rule]] = []
    for grammar, cleaned, what in (
        ("grammar", "grammar_ns", "second round's grammar"),
        ("negations", "negations_ns", "negated phrases (default)"),
        ("neg_small", "neg_small_ns", "negated phrases, 3 negations"),
    ):
        views: dict[str, Any] = {"grammar": grammar, "cleaned": cleaned}
        rows += [
            (f"{what}: second round's rule", sweep.rule(**views)),
            (f"{what}: + no free text with a phrase inside a sentence", sweep.rule(**views, sentence_veto=True)),
            (f"{what}: both second opinions must agree", sweep.rule(**views, both=True)),
            (f"{what}: margins sum >= 1", sweep.rule(**views, cleaned_sum=1.0)),
            (f"{what}: free text ratio >= 80", sweep.rule(**views, free=80.0)),
            (f"{what}: margin >= 3 alone", sweep.rule(**views, margin=3.0)),
            (f"{what}: margin alone (no second opinion)", sweep.rule(grammar=grammar, free=None, cleaned=None)),
            *((f"{what}: learned combiner, p >= {t}", combiner(sweep, grammar, cleaned, t)) for t in (0.9, 0.95, 0.97)),
            (f"{what}: ceiling", sweep.ceiling(grammar)),
        ]
    print(f"{len(every)} clips: {len(first)} of the first plan, {len(added)} added in the third round")
    print(f"{'rule':64s} {'first plan':>18s} | {'added':>18s} | {'all':>18s}")
    for name, rule in rows:
        cells = []
        for keys in (first, added, every):
            sweep.keys = keys
            r = sweep.evaluate(rule)
            cells.append(f"{100 * r['accuracy']:5.1f} %, wrong {r['wrong_motions']:3d}")
        sweep.keys = every
        print(f"{name:64s} " + " | ".join(cells))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", choices=["tune"], default="tune", help="tuning split only")
    parser.add_argument("--round", type=int, choices=[2, 3], default=3, help="which round's table")
    args = parser.parse_args(argv)
    if args.round == 3:
        return third_round(args.split)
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
