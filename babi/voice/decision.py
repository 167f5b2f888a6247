"""Command or chat, decided on what the recognizers heard (issue 10).

The closed-vocabulary recognizer decodes every utterance against a grammar made of the
command sentences (`IntentMatcher.grammar_sentences`: phrases with their fillers), the
negated phrases as chat sentences ("don't open up": `IntentMatcher.negated_sentences`), a
sink of common words that gives chat somewhere to go, and ``[unk]``. Its n best readings
are what the decision looks at:

- the first reading that is a whole command sentence names the candidate command
  (readings with ``[unk]`` or sink words around a phrase are not commands, by the same
  rule the intent matcher applies to typed text);
- the candidate's *margin* is its score minus the best score of any reading that is not
  that command (another command, or chat: a negated reading of it too); it must reach
  ``-tolerance`` for the command's risk: a false "dance" or "open" moves the body, a
  false "stop" moves nothing, so commands with a motion get the stricter tolerance. A
  command may carry its own (``Command.tolerance``), plugins' commands included;
- a second opinion: a moving command whose margin fell short still fires when the free
  recognizer's text, which decodes the model's whole vocabulary on the noise-suppressed
  audio, is close to one of that command's sentences (`DecisionConfig.free_agreement`,
  a rapidfuzz ratio), closer than to any other command's, and holds no negation. It
  costs the wait for the free text, only for those utterances.

The decision is a pure function of the readings, so one utterance's audio gives one
answer (the recognizer makes the readings deterministic, see `babi.voice.asr.Dither`).
Figures that chose the defaults: docs/voice.md, "Deciding".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from rapidfuzz import fuzz, process

from babi.config import DecisionConfig
from babi.intents import Intent, IntentMatcher, normalize_text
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
    agreement: float | None = None
    """How close the free text came to the command reading's command (rapidfuzz ratio;
    0 when it holds a negation; None: no second opinion asked)."""
    cleaned_margin: float | None = None
    """The same command's margin among the cleaned audio's readings (None: not asked, or
    that command is not the first command reading there)."""

    @property
    def is_command(self) -> bool:
        return self.intent.is_command


class CommandDecider:
    """Weighs the grammar recognizer's readings against the commands of one language."""

    def __init__(self, matcher: IntentMatcher, config: DecisionConfig | None = None) -> None:
        self.matcher = matcher
        self.config = config or DecisionConfig()
        by_sentence: dict[str, str] = {}
        for sentence in matcher.grammar_sentences():
            intent = matcher.match_whole(sentence)
            if intent.command is not None:
                by_sentence.setdefault(sentence, intent.command.name)
        self._sentences = list(by_sentence)
        self._names = list(by_sentence.values())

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

    def decide(
        self,
        readings: Sequence[Alternative],
        free_text: str | None = None,
        cleaned: Sequence[Alternative] = (),
    ) -> Decision:
        """`free_text`: the free recognizer's text, what chat gets; None without a free
        recognizer (grammar mode), then chat gets the best grammar reading and no second
        opinion is asked. `cleaned`: the second grammar recognizer's readings (of the
        cleaned audio), if there is one."""
        asked = free_text is not None
        if free_text is None:
            free_text = readings[0].text if readings else ""
        chat = self.matcher.match(free_text)
        if chat.is_command or chat.command is not None:
            # The free text is chat by this decision; it must not become a command in
            # the intent stage either, so the command-looking text is kept out of it.
            chat = Intent("chat", chat.text, language=chat.language)
        weighed = self._weigh(readings)
        if weighed is None:
            return Decision(chat, free_text, None)
        reading, intent, margin = weighed
        tolerance = self.tolerance(intent)
        if margin >= -tolerance:
            return Decision(intent, reading.text, margin, tolerance, reading.text)
        if not asked or not self.seconds(intent):
            return Decision(chat, free_text, margin, tolerance, reading.text)
        text = normalize_text(free_text)
        if self.matcher.negates(text):
            return Decision(chat, free_text, margin, tolerance, reading.text, 0.0)
        agreement = self.agreement(intent, text)
        other = self._weigh(cleaned)
        cleaned_margin = other[2] if other is not None and _name(other[1]) == _name(intent) else None
        fires = agreement >= self.config.free_agreement > 0 or (
            cleaned_margin is not None and margin + cleaned_margin >= 0
        )
        return Decision(
            intent if fires else chat,
            reading.text if fires else free_text,
            margin,
            tolerance,
            reading.text,
            agreement,
            cleaned_margin,
        )

    def _weigh(self, readings: Sequence[Alternative]) -> tuple[Alternative, Intent, float] | None:
        """The first reading that is a whole command sentence, its command, and its margin
        over the best reading that is not that command."""
        parsed = [(r, self.command_in(r.text)) for r in readings]
        for reading, intent in parsed:
            if intent is None:
                continue
            name = _name(intent)
            rival = max((r.score for r, i in parsed if r is not reading and _name(i) != name), default=-math.inf)
            return reading, intent, reading.score - rival
        return None

    def seconds(self, intent: Intent) -> bool:
        """Whether a second opinion may make `intent` a command when its margin fell short:
        commands that move the body (stop keeps its own, wide tolerance alone)."""
        command = intent.command
        return command is not None and command.motion is not None and not command.stop

    def agreement(self, intent: Intent, text: str) -> float:
        """How close the free recognizer's `text` (normalized) is to `intent`'s command:
        the best rapidfuzz ratio to one of its sentences (0-100), 0 if another command's
        sentence is closer."""
        if not text or not self._sentences:
            return 0.0
        best = process.extractOne(text, self._sentences, scorer=fuzz.ratio)
        if best is None or self._names[best[2]] != _name(intent):
            return 0.0
        return float(best[1])


def _name(intent: Intent | None) -> str | None:
    return intent.command.name if intent is not None and intent.command is not None else None
