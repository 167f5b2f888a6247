"""Every configured language at once: the utterance's language and its command."""

from __future__ import annotations

import pytest

from babi.intents import IntentMatcher
from babi.languages import MultilingualMatcher, script_language

BOTH = MultilingualMatcher(languages=("en", "zh"))


@pytest.mark.parametrize(
    ("text", "command", "language"),
    [
        ("打开。", "open", "zh"),
        ("open", "open", "en"),
        ("唱个歌吧!", "sing", "zh"),
        ("Sing please!", "sing", "en"),
        ("跳个舞吧!", "dance", "zh"),
        ("Dance please!", "dance", "en"),
        ("BaBi 打开", "open", "zh"),
        ("停", "stop", "zh"),
        ("please stop", "stop", "en"),
    ],
)
def test_commands_of_both_languages_match_with_their_language(text: str, command: str, language: str) -> None:
    intent = BOTH.match(text)
    assert intent.is_command and intent.command is not None
    assert (intent.command.name, intent.language) == (command, language)
    assert intent.reply == intent.command.reply(language)


def test_the_reply_is_in_the_utterances_language() -> None:
    assert BOTH.match("打开").reply == "你好,我叫波比。"
    assert BOTH.match("open").reply == "Hello, I am BaBi."


@pytest.mark.parametrize(
    ("text", "language"), [("我能和你聊天吗!", "zh"), ("Can I chat with you?", "en"), ("？！", "en")]
)
def test_chat_carries_its_script_language(text: str, language: str) -> None:
    intent = BOTH.match(text)
    assert intent.kind == "chat" and intent.language == language


@pytest.mark.parametrize("text", ["不要打开", "别打开", "don't open", "never open", "别跳舞"])
def test_negation_rules_stay_per_language(text: str) -> None:
    assert BOTH.match(text).kind == "chat"


def test_a_latin_command_inside_chinese_still_counts() -> None:
    intent = BOTH.match("请 open 一下")
    assert intent.command is not None and intent.command.name == "open" and intent.language == "en"


def test_one_language_only_behaves_as_the_single_matcher() -> None:
    en = MultilingualMatcher(languages=("en",))
    single = IntentMatcher(language="en")
    for text in ("open", "打开", "don't open", "turn around", "hello"):
        assert en.match(text) == single.match(text)
    zh_first = MultilingualMatcher(languages=("zh", "en"))
    assert zh_first.match("？").language == "zh"


def test_script_language_falls_back_to_the_first_configured() -> None:
    assert script_language("打开", ("en",)) == "en"
    assert script_language("12:30", ("zh", "en")) == "zh"
    assert script_language("hello 你好", ("en", "zh")) == "zh"


def test_no_language_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one language"):
        MultilingualMatcher(languages=())
