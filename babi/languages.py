"""Every configured language at once (config ``daemon.languages``): which language an
utterance is in, and which command, if any, it asks for.

The per-language rule stays in `babi.intents`: one `IntentMatcher` per language, each
with its own phrases and its own negation ("don't open" is English, "别打开" Chinese).
This layer only decides between them. The thesis' dialogue (6.2) is Chinese, its robot
answered in the language it was spoken to, and a family may well speak both; so nobody
should have to switch a setting to be understood.

An utterance's language is told by its script first: Han characters are Chinese, Latin
letters are English. The matchers of all languages are asked; a command found in the
script's language wins, a command found in another language comes next (a Chinese
speaker may say "open"), and an utterance that is no command is chat in its script's
language. Where the script names no configured language, the first configured one is
used. Matching all languages costs one regex scan per language (tens of microseconds).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

from babi.intents import DEFAULT_COMMANDS, DEFAULT_FILLERS, Command, Fillers, Intent, IntentMatcher

__all__ = ["SCRIPT_OF", "MultilingualMatcher", "script_language"]

_HAN = re.compile("[\u3400-\u4dbf\u4e00-\u9fff\uf900-\ufaff]")
_LATIN = re.compile("[A-Za-z\u00c0-\u024f]")

SCRIPT_OF: dict[str, re.Pattern[str]] = {"zh": _HAN, "en": _LATIN}
"""The script each language is written in (the first of these to occur decides)."""


def script_language(text: str, languages: Sequence[str]) -> str:
    """The language of `text` by its script: a configured language whose script occurs in
    it, Han before Latin (Chinese often carries a Latin name, "BaBi 打开"); else the first
    configured language."""
    for language in sorted(languages, key=lambda lang: lang != "zh"):
        pattern = SCRIPT_OF.get(language)
        if pattern is not None and pattern.search(text):
            return language
    return languages[0]


class MultilingualMatcher:
    """`IntentMatcher`'s interface over several languages; ``Intent.language`` says which."""

    def __init__(self, commands: Iterable[Command] = DEFAULT_COMMANDS, languages: Sequence[str] = ("en", "zh")) -> None:
        if not languages:
            raise ValueError("MultilingualMatcher needs at least one language")
        commands = list(commands)
        self.languages = tuple(languages)
        # Each language's phrases with every configured language's fillers: people mix
        # them ("请 open 一下", "BaBi 打开").
        fillers = Fillers(
            tuple(f for lang in self.languages for f in DEFAULT_FILLERS.get(lang, Fillers()).before),
            tuple(f for lang in self.languages for f in DEFAULT_FILLERS.get(lang, Fillers()).after),
        )
        self.matchers = {language: IntentMatcher(commands, language, fillers) for language in self.languages}
        self.commands = self.matchers[self.languages[0]].commands

    @property
    def language(self) -> str:
        return self.languages[0]

    def match(self, text: str) -> Intent:
        own = script_language(text, self.languages)
        intent = self.matchers[own].match(text)
        if intent.is_command:
            return intent
        for language in self.languages:
            if language != own:
                other = self.matchers[language].match(text)
                if other.is_command:
                    return other
        return intent
