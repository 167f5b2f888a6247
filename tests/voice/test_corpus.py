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
    for name, sentences in commands.items():
        for text in sentences:
            intent = MATCHER.match(text)
            assert intent.command is not None and intent.command.name == name, (split, text)


@pytest.mark.parametrize("split", ["tune", "test"])
def test_no_chat_sentence_moves_the_body_by_the_default_rule(split: str) -> None:
    chat = voice_corpus.TUNE_CHAT if split == "tune" else voice_corpus.TEST_CHAT
    for text in chat:
        intent = MATCHER.match(text)
        assert intent.command is None or intent.command.stop, (split, text, intent.command.name)
