"""Intent matching: is an utterance one of the robot's commands, or chat? (thesis 4.2)

The thesis' rule was "the text contains a key phrase of the command list". Tried on what
people say, that rule moves the body on chat ("is the shop open today" -> open, "I don't
want to dance" -> dance), so babi asks more of a command: the *whole* utterance must be a
command phrase with nothing but fillers around it -- a name or call before it ("BaBi",
"hey", "okay"), a polite frame ("please", "can you", "could you", "let's") and a tail
("please", "for me", "now", "again"). A command word inside a sentence is chat, and a
negation ("don't dance") is not a filler, so it is chat too. Stop commands are the
exception: a stop phrase anywhere that is not negated stops ("stop the dance"), because a
false stop moves nothing and a missed one is a safety problem.

The same phrases and fillers are what the voice front end's closed-vocabulary recognizer
is built from (`IntentMatcher.grammar_sentences`), so a sentence the recognizer is sure of
is a command by construction, as in Home Assistant's speech-to-phrase. Phrases and fillers
are per language ("en", "zh"). Normalisation handles case, punctuation, full-width forms
and the spaces a recogniser puts between Chinese characters. Matching is one precompiled
regex per utterance, well under a millisecond.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from babi.errors import ConfigError

__all__ = [
    "DEFAULT_COMMANDS",
    "DEFAULT_FILLERS",
    "Command",
    "Fillers",
    "Intent",
    "IntentMatcher",
    "command_phrases",
    "commands_from_config",
    "merge_commands",
    "normalize_text",
]

_CJK = "\u2e80-\u2fdf\u3040-\u30ff\u3100-\u31ff\u3400-\u4dbf\u4e00-\u9fff\uac00-\ud7af\uf900-\ufaff"
_CJK_CHAR = re.compile(f"[{_CJK}]")
_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "\u02bc": "'", "`": "'"})
_NON_WORD = re.compile(r"[^\w']+|_+")
_LOOSE_APOSTROPHE = re.compile(r"(?<!\w)'+|'+(?!\w)")
_CJK_GAP = re.compile(f"(?<=[{_CJK}]) +(?=[{_CJK}])")

# A phrase right after one of these is negated ("don't open", "never ever spin",
# "不要打开", "别停"). A filler word may sit between ("don't you open", "do not please stop",
# "i don't want you to stop").
_EN_NEGATION = re.compile(
    r"(?:^|\s)(?:don't|dont|do not|never|not|cannot|can't|won't|shouldn't|mustn't)"
    r"(?:\s+(?:want\s+(?:you\s+)?to|you|ever|please|to|yet|again))?\s*$"
)
_ZH_NEGATION = re.compile(r"(?:不要|不用|不许|不准|不能|千万别|别|甭|没|不)\s*$")
# Bare "not" is left out: the free recognizer hears "nod" as "not".
_EN_NEGATION_WORD = re.compile(r"(?:^|\s)(?:don't|dont|do not|never|cannot|can't|won't|shouldn't|mustn't)(?=\s|$)")
_ZH_NEGATION_WORD = re.compile(r"不要|不用|不许|不准|不能|千万别|别|甭")


def has_negation(text: str) -> bool:
    """Whether a negation word is anywhere in `text` (normalized): a recognizer's text
    that holds one does not vouch for a command."""
    return bool(_EN_NEGATION_WORD.search(text) or _ZH_NEGATION_WORD.search(text))


def normalize_text(text: str) -> str:
    """The form both phrases and utterances are compared in.

    NFKC folds full-width letters and punctuation (``ＯＰＥＮ！`` -> ``OPEN!``), case-fold
    removes case, punctuation becomes a space (an apostrophe inside a word stays, so
    "don't" keeps its meaning), runs of spaces collapse, and the spaces a recogniser puts
    between Chinese characters go away ("打 开" -> "打开").
    """
    text = unicodedata.normalize("NFKC", text).translate(_APOSTROPHES).casefold()
    text = _NON_WORD.sub(" ", text)
    text = _LOOSE_APOSTROPHE.sub(" ", text)
    text = " ".join(text.split())
    return _CJK_GAP.sub("", text)


def _is_cjk(text: str) -> bool:
    return _CJK_CHAR.search(text) is not None


@dataclass(frozen=True, slots=True)
class Command:
    """One entry of the command list (config ``commands.<name>``).

    `phrases` and `replies` are per language code ("en", "zh"). `motion` names a motion
    of the library (None: the command only answers). `preempt`: True aborts a running
    motion, False waits for it to end (queues), None follows ``motion.policy``. `stop`
    marks the stop command, which always aborts motion and speech.
    """

    name: str
    phrases: Mapping[str, tuple[str, ...]]
    replies: Mapping[str, str] = field(default_factory=dict)
    motion: str | None = None
    preempt: bool | None = None
    stop: bool = False
    tolerance: float | None = None
    """How far below the best other reading a voice decision for this command may be and
    still fire (`babi.voice.decision`); None: the default for its risk (moving or not)."""

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise ConfigError(f"command name must be a non-empty string, got {self.name!r}")
        if not any(self.phrases.values()):
            raise ConfigError(f"command {self.name!r} has no phrases")
        for lang, phrases in self.phrases.items():
            for phrase in phrases:
                if not isinstance(phrase, str) or not normalize_text(phrase):
                    raise ConfigError(f"command {self.name!r}: phrase {phrase!r} ({lang}) is empty after normalisation")

    @property
    def preempts(self) -> bool:
        """Aborts a running motion whatever ``motion.policy`` says."""
        return self.stop or self.preempt is True

    def reply(self, language: str = "en") -> str | None:
        """The prepared answer in `language`, else in English, else None (silent command)."""
        return self.replies.get(language) or self.replies.get("en") or None


@dataclass(frozen=True, slots=True)
class Intent:
    """What an utterance means: a command (with the phrase that matched) or chat."""

    kind: Literal["command", "chat"]
    text: str
    """The normalised utterance."""
    command: Command | None = None
    phrase: str | None = None
    """The normalised phrase that matched, None for chat."""
    language: str = "en"

    @property
    def is_command(self) -> bool:
        return self.kind == "command"

    @property
    def reply(self) -> str | None:
        return self.command.reply(self.language) if self.command else None


def _cmd(
    name: str,
    en: Sequence[str],
    zh: Sequence[str],
    motion: str | None,
    reply_en: str = "",
    reply_zh: str = "",
    *,
    stop: bool = False,
) -> Command:
    replies = {k: v for k, v in (("en", reply_en), ("zh", reply_zh)) if v}
    return Command(name, {"en": tuple(en), "zh": tuple(zh)}, replies, motion, None, stop)


DEFAULT_COMMANDS: list[Command] = [
    # Phrases and replies from thesis 3.4.3 (Figs. 35-40) and the dialogue of 6.2, with the
    # other ways people ask for the same motion.
    _cmd("open", ["open", "open up", "unfold"], ["打开"], "open", "Hello, I am BaBi.", "你好,我叫波比。"),
    _cmd("close", ["close", "close up", "fold up", "shut"], ["关闭", "合上"], "close"),
    _cmd(
        "come_on",
        ["come on", "come here", "come over here", "come to me", "come closer"],
        ["过来", "到这里来"],
        "come_on",
    ),
    _cmd("dance", ["dance", "do a dance", "start dancing"], ["跳个舞", "跳舞"], "dance", "Okay!", "好的!"),
    _cmd(
        "sing",
        ["sing", "sing a song", "sing me a song", "sing something", "start singing"],
        ["唱个歌", "唱歌", "唱首歌"],
        "sing",
        "Okay!",
        "好的!",
    ),
    _cmd(
        "rotate",
        ["rotate", "turn around", "spin", "spin around", "do a spin"],
        ["转圈", "转圈圈", "转个圈"],
        "rotation",
    ),
    _cmd(
        "stop",
        ["stop", "stop it", "stop that", "stop moving", "halt", "stop dancing", "stop singing", "stop the dance"],
        ["停", "停下"],
        None,
        stop=True,
    ),
]


def command_phrases(commands: Iterable[Command] | None = None, language: str = "en") -> tuple[str, ...]:
    """Every phrase of `commands` (the built-in list by default) in `language`, normalised,
    in order and without repeats: what the speech recognizer's grammar is made of."""
    commands = DEFAULT_COMMANDS if commands is None else commands
    phrases = (normalize_text(p) for c in commands for p in c.phrases.get(language, ()))
    return tuple(dict.fromkeys(p for p in phrases if p))


@dataclass(frozen=True, slots=True)
class Fillers:
    """What may stand around a command phrase in one language without making it chat.

    `before`: calls and polite frames ("babi", "hey", "please", "can you", "let's"), any
    number of them in any order; `after`: tails ("please", "for me", "now"). Kept short
    on purpose: every filler is also a path the recognizer's grammar offers.
    """

    before: tuple[str, ...] = ()
    after: tuple[str, ...] = ()
    negations: tuple[str, ...] = ()
    """What, said before a phrase, makes it chat ("don't", "please don't"): the grammar
    lists each phrase after each of them as a chat sentence, so a negated command is a
    rival reading with a score of its own (`IntentMatcher.negated_sentences`)."""


DEFAULT_FILLERS: dict[str, Fillers] = {
    "en": Fillers(
        before=(
            # "BaBi" as the small model's vocabulary can spell what people say for it:
            # "bah-bee", "bay-bee", "bar-bee", and "bab-eye" ("bob i", as espeak-ng reads
            # the name; docs/voice.md, Sixth round).
            "babi",
            "bobby",
            "baby",
            "barbie",
            "bob i",
            "hey babi",
            "hey bobby",
            "hey bob i",
            "okay babi",
            "okay bob i",
            "ok babi",
            "ok bob i",
            "hi babi",
            "hi bob i",
            "hey",
            "okay",
            "ok",
            "please",
            "now",
            "so",
            "come on",
            "let's",
            "can you",
            "could you",
            "would you",
            "will you",
            "i want you to",
            "go ahead and",
        ),
        after=(
            "please",
            "for me",
            "now",
            "again",
            "babi",
            "bobby",
            "baby",
            "bob i",
            "right now",
            "okay",
            "thanks",
            "thank you",
        ),
        negations=("don't", "do not", "please don't", "never", "i don't want you to"),
    ),
    "zh": Fillers(
        # The name in Latin letters too: "BaBi 打开" (thesis 6.2 writes the name in both).
        before=("波比", "babi", "请", "你", "给我", "我想看你", "我想听你", "快", "再"),
        after=("吧", "一下", "呀", "啊", "好吗", "好不好", "吧波比", "波比", "babi"),
        negations=("不要", "别", "请不要"),
    ),
}


def _alternation(items: Iterable[str]) -> str:
    return "|".join(re.escape(x) for x in sorted(set(items), key=len, reverse=True))


class IntentMatcher:
    """Find the command an utterance asks for (config ``commands``, ``language``).

    Only the phrases and fillers of `language` are used (the recogniser runs one language
    at a time); replies come in that language too. An utterance is a command when it is a
    phrase with fillers around it and nothing else; a stop phrase anywhere that is not
    negated stops, for safety. A later command with the same name or phrase overrides an
    earlier one, which is how plugins replace built-ins.
    """

    def __init__(
        self,
        commands: Iterable[Command] = DEFAULT_COMMANDS,
        language: str = "en",
        fillers: Fillers | None = None,
    ) -> None:
        self.language = language
        self.commands = merge_commands(commands)
        self.fillers = fillers if fillers is not None else DEFAULT_FILLERS.get(language, Fillers())
        self._by_phrase: dict[str, Command] = {}
        for command in self.commands:
            for phrase in command.phrases.get(language, ()):
                self._by_phrase[normalize_text(phrase)] = command
        self._before = tuple(dict.fromkeys(normalize_text(f) for f in self.fillers.before if normalize_text(f)))
        self._after = tuple(dict.fromkeys(normalize_text(f) for f in self.fillers.after if normalize_text(f)))
        self._whole: re.Pattern[str] | None = None
        self._stop_scan: re.Pattern[str] | None = None
        self._phrase_scan: re.Pattern[str] | None = None
        if not self._by_phrase:
            return
        cjk = any(_is_cjk(p) for p in self._by_phrase)
        sep = r"\s*" if cjk else r"\s+"
        # Chinese fillers need no space on either side ("请open一下"), others do.
        wide = [f for f in self._before if _is_cjk(f)]
        narrow = [f for f in self._before if not _is_cjk(f)]
        parts = [f"(?:{_alternation(narrow)}){sep}"] if narrow else []
        parts += [f"(?:{_alternation(wide)})\\s*"] if wide else []
        before = f"(?:{'|'.join(parts)})*" if parts else ""
        wide = [f for f in self._after if _is_cjk(f)]
        narrow = [f for f in self._after if not _is_cjk(f)]
        parts = [f"{sep}(?:{_alternation(narrow)})"] if narrow else []
        parts += [f"\\s*(?:{_alternation(wide)})"] if wide else []
        after = f"(?:{'|'.join(parts)})*" if parts else ""
        self._whole = re.compile(f"^{before}(?P<phrase>{_alternation(self._by_phrase)}){after}$")
        stops = [p for p, c in self._by_phrase.items() if c.stop]
        if stops:
            self._stop_scan = _scan(stops)
        self._phrase_scan = _scan(list(self._by_phrase))

    def match(self, text: str) -> Intent:
        normalized = normalize_text(text)
        whole = self.match_whole(normalized)
        if whole.is_command:
            return whole
        if self._stop_scan is not None:
            for m in self._stop_scan.finditer(normalized):
                phrase = m.group(1)
                if not self._negated(normalized, m.start(1), phrase):
                    return Intent("command", normalized, self._by_phrase[phrase], phrase, self.language)
        return Intent("chat", normalized, language=self.language)

    def match_whole(self, text: str) -> Intent:
        """`match` without the stop-anywhere rule: a command only when the whole
        utterance is one (what ends an utterance early, so chat with a "stop" in it is
        not cut short)."""
        normalized = normalize_text(text)
        if self._whole is not None and (m := self._whole.match(normalized)):
            phrase = m.group("phrase")
            return Intent("command", normalized, self._by_phrase[phrase], phrase, self.language)
        return Intent("chat", normalized, language=self.language)

    @property
    def phrases(self) -> tuple[str, ...]:
        """Every command phrase of the language, normalised."""
        return tuple(self._by_phrase)

    def grammar_sentences(self) -> list[str]:
        """Sentences a closed-vocabulary recognizer can be built from: each phrase alone,
        after each `before` filler and before each `after` filler. A bigram model over them
        (what vosk makes of a grammar) also allows chains of fillers. Only fillers in the
        language's own script: one recognizer hears one language."""
        cjk = any(_is_cjk(p) for p in self._by_phrase)
        before = [b for b in self._before if _is_cjk(b) == cjk]
        after = [a for a in self._after if _is_cjk(a) == cjk]
        sentences: list[str] = []
        for phrase in self._by_phrase:
            sentences.append(phrase)
            sentences += [f"{b} {phrase}" for b in before]
            sentences += [f"{phrase} {a}" for a in after]
        return sentences

    def negated_sentences(self) -> list[str]:
        """Each phrase after each of the language's negations ("don't open up"): chat
        sentences for the grammar, so the recognizer weighs the negated reading against
        the bare command instead of having only loose sink words for it."""
        cjk = any(_is_cjk(p) for p in self._by_phrase)
        sep = "" if cjk else " "
        negations = [normalize_text(n) for n in self.fillers.negations if _is_cjk(n) == cjk and normalize_text(n)]
        return [f"{n}{sep}{phrase}" for phrase in self._by_phrase for n in dict.fromkeys(negations)]

    def negates(self, text: str) -> bool:
        """Whether `text` holds a negation word, or negates one of the command phrases it
        holds ("you should not turn around"): such a recognizer's text does not vouch for
        a command."""
        normalized = normalize_text(text)
        if has_negation(normalized):
            return True
        if self._phrase_scan is None:
            return False
        return any(self._negated(normalized, m.start(1), m.group(1)) for m in self._phrase_scan.finditer(normalized))

    def ends_in_tail(self, text: str) -> bool:
        """Whether `text` ends in one of the language's tails ("dance for me"): a command
        sentence that does not may still be going on."""
        normalized = normalize_text(text)
        return any(normalized.endswith(t if _is_cjk(t) else f" {t}") or normalized == t for t in self._after)

    @staticmethod
    def _negated(text: str, start: int, phrase: str) -> bool:
        before = text[:start]
        if not before:
            return False
        pattern = _ZH_NEGATION if _is_cjk(phrase[0]) else _EN_NEGATION
        return pattern.search(before) is not None


def _scan(phrases: list[str]) -> re.Pattern[str]:
    """Finds each of `phrases` (longest first) as whole words anywhere, overlaps included."""
    alternatives = []
    for phrase in sorted(phrases, key=len, reverse=True):
        left = "" if _is_cjk(phrase[0]) else r"(?<!\w)"
        right = "" if _is_cjk(phrase[-1]) else r"(?!\w)"
        alternatives.append(f"{left}{re.escape(phrase)}{right}")
    return re.compile(f"(?=({'|'.join(alternatives)}))")


def merge_commands(*lists: Iterable[Command]) -> list[Command]:
    """Concatenate command lists; a later command with the same name replaces the earlier."""
    merged: dict[str, Command] = {}
    for commands in lists:
        for command in commands:
            merged.pop(command.name, None)
            merged[command.name] = command
    return list(merged.values())


def commands_from_config(
    table: Mapping[str, Any], *, source: str = "config", locate: Callable[[str], str] | None = None
) -> list[Command]:
    """Build commands from ``[commands.<name>]`` tables: `babi.config.CommandConfig`s, or plain
    mappings of that shape (a plugin's settings). Errors name the file (`source`, or the
    line `locate` finds), the command and the key."""
    from babi.config import CommandConfig, bind_section

    commands = []
    for name, entry in table.items():
        key = f"commands.{name}"
        where = locate(key) if locate is not None else source
        spec = entry if isinstance(entry, CommandConfig) else bind_section(CommandConfig, entry, key=key, source=source)
        try:
            commands.append(
                Command(
                    str(name),
                    dict(spec.phrases),
                    dict(spec.reply),
                    spec.motion,
                    spec.preempt,
                    spec.stop,
                    spec.tolerance,
                )
            )
        except ConfigError as exc:
            raise ConfigError(f"{where}: {key}: {exc}", key=key) from None
    return commands
