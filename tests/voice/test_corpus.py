"""The voice corpus's splits, as text: disjoint, commands covered by the default phrases and
fillers, chat never a moving command (benchmarks/voice_corpus.py)."""

from __future__ import annotations

import pytest

from benchmarks import voice_corpus
from benchmarks.voice import _matcher

MATCHER = _matcher()


def test_the_splits_share_no_sentence_voice_or_babble_text() -> None:
    voice_corpus.check_disjoint()


@pytest.mark.parametrize("split", ["tune", "test"])
def test_every_command_sentence_is_its_command_by_the_default_rule(split: str) -> None:
    commands = voice_corpus.TUNE_COMMANDS if split == "tune" else voice_corpus.TEST_COMMANDS
    extra = [p for table in voice_corpus.ADDED_TUNE_COMMANDS for p in table.items()] if split == "tune" else []
    for name, sentences in [*commands.items(), *extra]:
        for text in sentences:
            intent = MATCHER.match(text)
            assert intent.command is not None and intent.command.name == name, (split, text)


@pytest.mark.parametrize("split", ["tune", "test"])
def test_no_chat_sentence_moves_the_body_by_the_default_rule(split: str) -> None:
    chat = voice_corpus.TUNE_CHAT + voice_corpus.TUNE_EXTRA_CHAT if split == "tune" else voice_corpus.TEST_CHAT
    for text in chat:
        intent = MATCHER.match(text)
        assert intent.command is None or intent.command.stop, (split, text, intent.command.name)


def test_the_clips_added_in_the_third_round_come_after_the_first_plan() -> None:
    """Every clip of the first plan stays what it was: the same sentences, voices and seeds."""
    plan = voice_corpus._plan("tune")
    first = [p for p in plan if not voice_corpus.added(f"{p[0]}|{p[1]}|{p[3].label}|clean")]
    assert plan[: len(first)] == first and len(first) == 338
    assert len(voice_corpus._plan("test")) == 328
