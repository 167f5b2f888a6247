"""Command or chat on the grammar recognizer's readings (no model needed)."""

from __future__ import annotations

import math

import pytest

from babi.config import DecisionConfig
from babi.errors import ConfigError
from babi.intents import DEFAULT_COMMANDS, Command, IntentMatcher
from babi.voice.asr import Alternative
from babi.voice.decision import CommandDecider
from babi.voice.grammar import grammar_for, sink_words

MATCHER = IntentMatcher(DEFAULT_COMMANDS)
DECIDER = CommandDecider(MATCHER, DecisionConfig(tolerance_moving=0.0, tolerance_still=4.0))


def readings(*pairs: tuple[str, float]) -> list[Alternative]:
    return [Alternative(t, s) for t, s in pairs]


def test_a_command_reading_ahead_of_every_other_reading_fires() -> None:
    d = DECIDER.decide(readings(("babi dance please", 100.0), ("babi dance", 99.0), ("men please", 97.5)), "")
    assert d.is_command and d.intent.command is not None and d.intent.command.name == "dance"
    assert d.text == "babi dance please" and d.margin == pytest.approx(2.5)


def test_a_moving_command_behind_a_chat_reading_is_chat() -> None:
    d = DECIDER.decide(readings(("is the shop open today", 100.0), ("open", 99.0)), "is the shop open today")
    assert not d.is_command and d.text == "is the shop open today"
    assert d.margin == pytest.approx(-1.0) and d.reading == "open"


def test_stop_gets_the_wider_tolerance() -> None:
    d = DECIDER.decide(readings(("top", 100.0), ("stop", 97.0)), "top")
    assert d.is_command and d.intent.command is not None and d.intent.command.stop
    d = DECIDER.decide(readings(("top", 100.0), ("stop", 95.0)), "top")
    assert not d.is_command


def test_unknown_words_make_a_reading_chat() -> None:
    d = DECIDER.decide(readings(("[unk] open", 100.0), ("open [unk]", 99.0)), "hope it opens")
    assert not d.is_command and d.margin is None


def test_a_commands_own_tolerance_wins() -> None:
    wave = Command("wave", {"en": ("wave",)}, motion="wave", tolerance=3.0)
    decider = CommandDecider(IntentMatcher([*DEFAULT_COMMANDS, wave]))
    assert decider.decide(readings(("weigh", 100.0), ("wave", 98.0)), "weigh").is_command
    assert not decider.decide(readings(("weigh", 100.0), ("dance", 98.0)), "weigh").is_command


def test_chat_whose_free_text_looks_like_a_command_stays_chat_without_the_second_opinion() -> None:
    decider = CommandDecider(IntentMatcher(DEFAULT_COMMANDS), DecisionConfig(free_agreement=0))
    d = decider.decide(readings(("them", 100.0), ("dance", 96.0)), "dance")
    assert not d.is_command and d.intent.kind == "chat" and d.text == "dance"


def test_the_free_text_agreeing_makes_a_short_margin_a_command() -> None:
    d = DECIDER.decide(readings(("them", 100.0), ("dance", 96.0)), "dance please")
    assert d.is_command and d.intent.command and d.intent.command.name == "dance"
    assert d.margin == -4.0 and d.agreement == 100.0 and d.text == "dance"


def test_the_free_text_must_be_close_to_that_command_and_to_no_other() -> None:
    short = readings(("them", 100.0), ("dance", 96.0))
    assert not DECIDER.decide(short, "then").is_command
    d = DECIDER.decide(short, "sing a song")
    assert not d.is_command and d.agreement == 0.0
    assert not DECIDER.decide(readings(("them", 100.0), ("dance", 80.0)), "hands").is_command


def test_a_negation_in_the_free_text_gives_no_second_opinion() -> None:
    d = DECIDER.decide(readings(("don't dance", 100.0), ("dance", 96.0)), "don't dance")
    assert not d.is_command and d.agreement == 0.0 and d.text == "don't dance"
    assert not DECIDER.decide(readings(("no open", 100.0), ("open", 95.0)), "please do not open").is_command


def test_the_cleaned_audio_s_readings_can_make_up_the_margin() -> None:
    raw = readings(("them", 100.0), ("dance", 98.0))
    d = DECIDER.decide(raw, "then", cleaned=readings(("dance please", 90.0), ("them", 87.0)))
    assert d.is_command and d.cleaned_margin == 3.0 and d.margin == -2.0
    assert not DECIDER.decide(raw, "then", cleaned=readings(("dance", 90.0), ("them", 91.0))).is_command
    assert not DECIDER.decide(raw, "then", cleaned=readings(("sing", 90.0), ("them", 80.0))).is_command
    assert not DECIDER.decide(raw, "don't", cleaned=readings(("dance", 90.0), ("them", 80.0))).is_command
    assert not DECIDER.decide(raw, None, cleaned=readings(("dance", 90.0), ("them", 80.0))).is_command


def test_commands_that_move_nothing_keep_their_tolerance_alone() -> None:
    d = DECIDER.decide(readings(("top", 100.0), ("stop", 95.0)), "stop")
    assert not d.is_command and d.agreement is None


def test_the_only_reading_has_an_infinite_margin() -> None:
    d = DECIDER.decide(readings(("open up", 50.0)), "")
    assert d.is_command and d.margin == math.inf


def test_without_a_free_recognizer_chat_gets_the_best_reading() -> None:
    d = DECIDER.decide(readings(("what time is it", 10.0)), None)
    assert not d.is_command and d.text == "what time is it"


def test_grammar_has_every_command_sentence_weighted_and_the_sink() -> None:
    g = grammar_for(MATCHER, 100, weight=3)
    assert g.count("babi dance") == 3 and g.count("dance please") == 3
    assert sink_words("en")[:100] == tuple(g[-100:])
    assert "the" in g and "don't" in sink_words("en")
    assert sink_words("xx") == ()


def test_negated_phrases_are_chat_sentences_of_the_grammar() -> None:
    g = grammar_for(MATCHER, 100, negations=True)
    assert {"don't open up", "do not close", "please don't turn around", "never dance"} <= set(g)
    assert "don't open up" not in grammar_for(MATCHER, 100)
    for sentence in MATCHER.negated_sentences():
        assert not MATCHER.match(sentence).is_command, sentence
    zh = IntentMatcher(DEFAULT_COMMANDS, language="zh")
    assert "别打开" in zh.negated_sentences() and not zh.match("别打开").is_command


def test_a_negated_reading_is_a_rival_the_margin_is_taken_against() -> None:
    d = DECIDER.decide(readings(("open up", 100.0), ("don't open up", 99.5)), "don't open up")
    assert d.margin == pytest.approx(0.5)
    strict = CommandDecider(MATCHER, DecisionConfig(tolerance_moving=-2.0))
    assert not strict.decide(readings(("open up", 100.0), ("don't open up", 99.5)), "don't open up").is_command
    assert strict.decide(readings(("open up", 100.0), ("don't open up", 97.5)), None).is_command


def test_sentences_that_end_in_a_tail() -> None:
    assert MATCHER.ends_in_tail("please dance for me") and MATCHER.ends_in_tail("open up please")
    assert not MATCHER.ends_in_tail("please dance") and not MATCHER.ends_in_tail("open up")
    assert IntentMatcher(DEFAULT_COMMANDS, language="zh").ends_in_tail("打开吧")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"alternatives": 0}, "voice.decision.alternatives"),
        ({"tolerance_moving": math.nan}, "voice.decision.tolerance_moving"),
        ({"sink_words": -1}, "voice.decision.sink_words"),
        ({"command_weight": 0}, "voice.decision.command_weight"),
    ],
)
def test_settings_are_checked(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        DecisionConfig(**kwargs)  # type: ignore[arg-type]
