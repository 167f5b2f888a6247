"""The closed vocabulary the command recognizer decodes against.

Vosk estimates a bigram model from the sentences it is given (phrases the grammar lists
more often weigh more), so the grammar is: every command sentence (a phrase alone, after
each filler, before each tail: `IntentMatcher.grammar_sentences`), the stop words, and a
sink of the language's most common words, one per sentence. The sink is what chat
decodes into ("is the shop open today" -> "is the shop open today", not "open"), and
negations are among its words ("don't dance" stays "don't dance"). Measured on the
tuning corpus (docs/voice.md, "Deciding"): 1000 sink words took the false commands on
chat from 24 to 10 of 790 clips at equal tolerance. The negated phrases ("don't open up")
are chat sentences of their own (third round), so a lost "don't" costs the command reading
score against a whole rival sentence rather than against a loose sink word.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cache
from importlib import resources

from babi.intents import IntentMatcher, normalize_text


def _word_list(name: str) -> list[str]:
    try:
        text = resources.files("babi.voice").joinpath(f"words/{name}").read_text(encoding="utf-8")
    except (FileNotFoundError, OSError):
        return []
    words = (line.strip() for line in text.splitlines())
    return [w for w in words if w and not w.startswith("#")]


@cache
def sink_words(language: str) -> tuple[str, ...]:
    """The language's common words, most frequent first (``babi/voice/words/<lang>.txt``),
    without the ones found to steal commands (``<lang>.confusable.txt``); none for a
    language without a list."""
    confusable = set(_word_list(f"{language}.confusable.txt"))
    return tuple(w for w in _word_list(f"{language}.txt") if w not in confusable)


def grammar_for(
    matcher: IntentMatcher, sink: int, *, extra: Iterable[str] = (), weight: int = 1, negations: bool = False
) -> list[str]:
    """The grammar's sentences for `matcher`'s commands, each listed `weight` times, with
    `negations` the negated phrases as chat sentences (`IntentMatcher.negated_sentences`),
    then the first `sink` common words (repeats are what vosk counts, so they stay)."""
    commands = list(dict.fromkeys(s for s in [*matcher.grammar_sentences(), *map(normalize_text, extra)] if s))
    negated = [s for s in matcher.negated_sentences() if s not in commands] if negations else []
    return commands * weight + negated + list(sink_words(matcher.language)[:sink])
