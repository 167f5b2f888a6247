"""Intent matching: is an utterance one of the robot's commands, or chat? (thesis 4.2)

The thesis' rule is simple on purpose: the recognised text is an instruction if it
contains a key phrase of the command list, otherwise it is chat for the chat backend.
babi keeps that rule and makes it robust to what a recogniser really produces: case,
punctuation, full-width forms, spaces between Chinese characters, a longer phrase that
contains a shorter one ("turn around" over "turn"), and negation ("don't open" is not
an order to open). Matching is one precompiled regex scan per utterance, well under a
millisecond, because the daemon's budget from request to first motor code is 20 ms.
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
    "Command",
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
# "不要打开", "别停"). A filler word may sit between ("don't you open", "do not please stop").
_EN_NEGATION = re.compile(
    r"(?:^|\s)(?:don't|dont|do not|never|not|cannot|can't|won't|shouldn't|mustn't)"
    r"(?:\s+(?:you|ever|please|to|yet|again))?\s*$"
)
_ZH_NEGATION = re.compile(r"(?:不要|不用|不许|不准|不能|千万别|别|甭|没|不)\s*$")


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
    # Phrases and replies from thesis 3.4.3 (Figs. 35-40) and the dialogue of 6.2.
    _cmd("open", ["open", "open up"], ["打开"], "open", "Hello, I am BaBi.", "你好,我叫波比。"),
    _cmd("close", ["close", "close up", "fold up"], ["关闭", "合上"], "close"),
    _cmd("come_on", ["come on", "come here"], ["过来"], "come_on"),
    _cmd("dance", ["dance"], ["跳个舞", "跳舞"], "dance", "Okay!", "好的!"),
    _cmd("sing", ["sing", "sing a song"], ["唱个歌", "唱歌"], "sing", "Okay!", "好的!"),
    _cmd("rotate", ["rotate", "turn around", "spin"], ["转圈"], "rotation"),
    _cmd("stop", ["stop"], ["停"], None, stop=True),
]


def command_phrases(commands: Iterable[Command] | None = None, language: str = "en") -> tuple[str, ...]:
    """Every phrase of `commands` (the built-in list by default) in `language`, normalised,
    in order and without repeats: what the speech recognizer's grammar is made of."""
    commands = DEFAULT_COMMANDS if commands is None else commands
    phrases = (normalize_text(p) for c in commands for p in c.phrases.get(language, ()))
    return tuple(dict.fromkeys(p for p in phrases if p))


class IntentMatcher:
    """Find the command an utterance asks for (config ``commands``, ``language``).

    Only the phrases of `language` are matched (the recogniser runs one language at a
    time); replies come in that language too. When several phrases occur, the longest
    one that is not negated wins, ties going to the earliest; a stop phrase beats any
    other ("stop the dance" stops), for safety. A later command with the same name or
    phrase overrides an earlier one, which is how plugins replace built-ins.
    """

    def __init__(self, commands: Iterable[Command] = DEFAULT_COMMANDS, language: str = "en") -> None:
        self.language = language
        self.commands = merge_commands(commands)
        self._by_phrase: dict[str, Command] = {}
        for command in self.commands:
            for phrase in command.phrases.get(language, ()):
                self._by_phrase[normalize_text(phrase)] = command
        if not self._by_phrase:
            self._scan: re.Pattern[str] | None = None
            return
        alternatives = []
        for phrase in sorted(self._by_phrase, key=len, reverse=True):
            body = re.escape(phrase)
            left = "" if _is_cjk(phrase[0]) else r"(?<!\w)"
            right = "" if _is_cjk(phrase[-1]) else r"(?!\w)"
            alternatives.append(f"{left}{body}{right}")
        # A lookahead match is empty, so the scan tries every start position and finds
        # the longest phrase at each one, overlapping matches included.
        self._scan = re.compile(f"(?=({'|'.join(alternatives)}))")

    def match(self, text: str) -> Intent:
        normalized = normalize_text(text)
        best: tuple[bool, int, str] | None = None
        if self._scan is not None:
            for m in self._scan.finditer(normalized):
                phrase = m.group(1)
                if self._negated(normalized, m.start(1), phrase):
                    continue
                rank = (self._by_phrase[phrase].stop, len(phrase), phrase)
                if best is None or rank[:2] > best[:2]:
                    best = rank
        if best is None:
            return Intent("chat", normalized, language=self.language)
        phrase = best[2]
        return Intent("command", normalized, self._by_phrase[phrase], phrase, self.language)

    @staticmethod
    def _negated(text: str, start: int, phrase: str) -> bool:
        before = text[:start]
        if not before:
            return False
        pattern = _ZH_NEGATION if _is_cjk(phrase[0]) else _EN_NEGATION
        return pattern.search(before) is not None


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
                Command(str(name), dict(spec.phrases), dict(spec.reply), spec.motion, spec.preempt, spec.stop)
            )
        except ConfigError as exc:
            raise ConfigError(f"{where}: {key}: {exc}", key=key) from None
    return commands
