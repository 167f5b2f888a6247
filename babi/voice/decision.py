"""Command or chat, decided on what the recognizers heard (issue 10).

The closed-vocabulary recognizer decodes every utterance against a grammar made of the
command sentences (`IntentMatcher.grammar_sentences`: phrases with their fillers), a sink
of common words that gives chat somewhere to go, negation words among them, and
``[unk]``. Its n best readings are what the decision looks at:

- the first reading that is a whole command sentence names the candidate command
  (readings with ``[unk]`` or sink words around a phrase are not commands, by the same
  rule the intent matcher applies to typed text);
- the candidate's *margin* is its score minus the best score of any reading that is not
  that command (another command, or chat); it must reach ``-tolerance`` for the
  command's risk: a false "dance" or "open" moves the body, a false "stop" moves
  nothing, so commands with a motion get the stricter tolerance. A command may carry its
  own (``Command.tolerance``), plugins' commands included.

The decision is a pure function of the readings, so one utterance's audio gives one
answer (the recognizer makes the readings deterministic, see `babi.voice.asr.Dither`).
Figures that chose the defaults: docs/voice.md, "Deciding".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from babi.config import DecisionConfig
from babi.intents import Intent, IntentMatcher
from babi.voice.asr import UNK, Alternative


@dataclass(frozen=True, slots=True)
class Decision:
    """What the front end makes of one utterance."""

    intent: Intent
    """The command (`intent.phrase` the matched phrase) or chat."""
    text: str
    """The grammar sentence for a command; for chat, the free recognizer's text."""
    margin: float | None
    """The command reading's score minus the best other reading's (None: no command
    reading at all); what the tolerance is compared with."""
    tolerance: float | None = None
    reading: str | None = None
    """The command reading that was weighed, accepted or not."""

    @property
    def is_command(self) -> bool:
        return self.intent.is_command


class CommandDecider:
    """Weighs the grammar recognizer's readings against the commands of one language."""

    def __init__(self, matcher: IntentMatcher, config: DecisionConfig | None = None) -> None:
        self.matcher = matcher
        self.config = config or DecisionConfig()

    def tolerance(self, intent: Intent) -> float:
        command = intent.command
        assert command is not None
        if command.tolerance is not None:
            return command.tolerance
        moves = command.motion is not None and not command.stop
        return self.config.tolerance_moving if moves else self.config.tolerance_still

    def command_in(self, text: str) -> Intent | None:
        """The command `text` is as a whole (``[unk]`` anywhere makes it none). Stop
        phrases inside a sentence, which stop typed text, do not count in a reading: on
        the test split they stopped 59 of 1211 chat clips ("is the shop open today" read
        as "isn't stop open today"), eating the chat's answer."""
        if not text or UNK in text.split():
            return None
        intent = self.matcher.match_whole(text)
        return intent if intent.is_command else None

    def from_text(self, text: str) -> Decision:
        """A decision on one text with no readings (a remote recognizer): the typed-text rule."""
        return Decision(self.matcher.match(text), text, None)

    def decide(self, readings: Sequence[Alternative], free_text: str | None = None) -> Decision:
        """`free_text`: the free recognizer's text, what chat gets; None without a free
        recognizer (grammar mode), then chat gets the best grammar reading."""
        if free_text is None:
            free_text = readings[0].text if readings else ""
        chat = self.matcher.match(free_text)
        if chat.is_command or chat.command is not None:
            # The free text is chat by this decision; it must not become a command in
            # the intent stage either, so the command-looking text is kept out of it.
            chat = Intent("chat", chat.text, language=chat.language)
        parsed = [(r, self.command_in(r.text)) for r in readings]
        for reading, intent in parsed:
            if intent is None:
                continue
            name = intent.command.name if intent.command else None
            rivals = [
                r.score
                for r, i in parsed
                if r is not reading and (i is None or i.command is None or i.command.name != name)
            ]
            rival = max(rivals, default=-math.inf)
            margin = reading.score - rival
            tolerance = self.tolerance(intent)
            if margin >= -tolerance:
                return Decision(intent, reading.text, margin, tolerance, reading.text)
            return Decision(chat, free_text, margin, tolerance, reading.text)
        return Decision(chat, free_text, None)
