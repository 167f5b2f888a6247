"""Intent matching: the thesis' dialogue (6.2), normalisation, longest match, negation."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from babi.errors import ConfigError
from babi.intents import (
    DEFAULT_COMMANDS,
    Command,
    Intent,
    IntentMatcher,
    commands_from_config,
    merge_commands,
    normalize_text,
)

EN = IntentMatcher(DEFAULT_COMMANDS, language="en")
ZH = IntentMatcher(DEFAULT_COMMANDS, language="zh")


@pytest.mark.parametrize(
    ("text", "command", "reply", "motion"),
    [
        ("Open.", "open", "Hello, I am BaBi.", "open"),
        ("Sing please!", "sing", "Okay!", "sing"),
        ("Dance please!", "dance", "Okay!", "dance"),
        ("Close", "close", None, "close"),
        ("Come on!", "come_on", None, "come_on"),
        ("come here, BaBi", "come_on", None, "come_on"),
        ("Can you spin?", "rotate", None, "rotation"),
        ("Stop!", "stop", None, None),
    ],
)
def test_english_commands(text, command, reply, motion):
    intent = EN.match(text)
    assert intent.kind == "command" and intent.is_command
    assert intent.command.name == command
    assert intent.reply == reply
    assert intent.command.motion == motion


@pytest.mark.parametrize(
    ("text", "command", "reply"),
    [
        ("打开。", "open", "你好,我叫波比。"),
        ("唱个歌吧!", "sing", "好的!"),
        ("跳个舞吧!", "dance", "好的!"),
        ("合上", "close", None),
        ("关闭吧", "close", None),
        ("过来", "come_on", None),
        ("转圈圈", "rotate", None),
        ("停!", "stop", None),
        ("我想看你跳舞", "dance", "好的!"),
        ("打 开", "open", "你好,我叫波比。"),
    ],
)
def test_chinese_commands(text, command, reply):
    intent = ZH.match(text)
    assert intent.command is not None and intent.command.name == command
    assert intent.reply == reply
    assert intent.language == "zh"


@pytest.mark.parametrize(
    "text",
    [
        "Can I chat with you?",
        "Are you happy?",
        "What is Newton's first law?",
        "Tell me a joke",
        "How do I cook braised pork?",
        "",
        "   ",
        "!!!",
    ],
)
def test_thesis_chat_lines_are_chat(text):
    intent = EN.match(text)
    assert intent == Intent("chat", normalize_text(text), language="en")
    assert intent.reply is None


@pytest.mark.parametrize("text", ["我能和你聊天吗!", "你高兴吗?", "红烧肉怎么做?", "牛顿第一定律是什么?", "说个笑话。"])
def test_thesis_chinese_chat_lines_are_chat(text):
    assert ZH.match(text).kind == "chat"


@pytest.mark.parametrize(
    "text",
    [
        "don't open",
        "Do not open!",
        "never open the box",
        "Don\u2019t open",
        "dont open",
        "please don't stop",
        "never ever spin",
        "do not you dare... no: do not dance",
        "i don't want you to stop",
        "I don't want to stop",
    ],
)
def test_negated_phrases_are_not_commands(text):
    assert EN.match(text).kind == "chat", text


@pytest.mark.parametrize("text", ["不要打开", "别打开", "别停", "他不停地说", "不要跳舞"])
def test_chinese_negation(text):
    assert ZH.match(text).kind == "chat", text


@pytest.mark.parametrize(
    "text",
    [
        "is the shop open today",
        "the doors were closed early",
        "opening hours",
        "the closet is full of clothes",
        "I don't want to dance",
        "please do not open the box, just dance",
        "my sister dances ballet",
        "come on, that is not true",
        "babi",
        "hey babi",
        "please",
    ],
)
def test_command_words_inside_sentences_are_chat(text):
    """Issue 10: a command is the whole utterance, not a command word inside a sentence."""
    assert EN.match(text).kind == "chat", text


@pytest.mark.parametrize(
    ("text", "command"),
    [
        ("come on, dance", "dance"),
        ("BaBi, could you open up please", "open"),
        ("hey babi, sing me a song", "sing"),
        ("let's dance", "dance"),
        ("can you turn around for me", "rotate"),
        ("okay babi stop", "stop"),
        ("come on", "come_on"),
        ("please please dance", "dance"),
        ("bob i, open", "open"),
        ("come here bob i", "come_on"),
    ],
)
def test_fillers_around_a_phrase_keep_it_a_command(text, command):
    assert EN.match(text).command.name == command


@pytest.mark.parametrize("text", ["opener", "reopen", "disclose", "singer", "dancing", "spinach", "stopwatch"])
def test_word_boundaries(text):
    assert EN.match(text).kind == "chat", text


def test_normalisation():
    assert normalize_text("  ＯＰＥＮ！！  ") == "open"
    assert normalize_text("Turn\tAROUND,   now") == "turn around now"
    assert normalize_text("Don\u2019t   'open'") == "don't open"
    assert normalize_text("打 开 吧。") == "打开吧"
    assert normalize_text("come_on") == "come on"
    assert EN.match("ＳＩＮＧ　ＰＬＥＡＳＥ！").command.name == "sing"


def test_longest_phrase_wins():
    turn = Command("turn", {"en": ("turn",)}, {"en": "Turning."}, "turn_a_bit")
    matcher = IntentMatcher([*DEFAULT_COMMANDS, turn])
    assert matcher.match("turn").command.name == "turn"
    intent = matcher.match("please turn around")
    assert intent.command.name == "rotate" and intent.phrase == "turn around"
    wave = Command("wave", {"en": ("wave hello",)}, motion="wave")
    hello = Command("hello", {"en": ("say",)})
    m2 = IntentMatcher([hello, wave])
    assert m2.match("wave hello").command.name == "wave"
    # Two phrases in one utterance is not one command: chat.
    assert m2.match("say wave hello").kind == "chat"


def test_grammar_sentences_cover_every_phrase_with_fillers():
    sentences = set(EN.grammar_sentences())
    assert {"dance", "babi dance", "can you dance", "dance please", "dance for me"} <= sentences
    assert all(EN.match(s).kind == "command" for s in sentences)


def test_stop_beats_longer_phrases_and_always_preempts():
    intent = EN.match("stop the dance")
    assert intent.command.name == "stop" and intent.command.stop and intent.command.preempts
    calm = Command("calm", {"en": ("stop",)}, preempt=False, stop=True)
    assert calm.preempts


def test_plugin_command_replaces_builtin_by_name():
    custom = Command("open", {"en": ("open sesame", "open")}, {"en": "Ta-da!"}, "open")
    matcher = IntentMatcher(merge_commands(DEFAULT_COMMANDS, [custom]))
    assert matcher.match("open sesame").reply == "Ta-da!"
    assert [c.name for c in matcher.commands].count("open") == 1


def test_language_without_phrases_is_all_chat():
    assert IntentMatcher(DEFAULT_COMMANDS, language="fr").match("ouvre").kind == "chat"


def test_reply_falls_back_to_english():
    cmd = Command("wave", {"en": ("wave",), "de": ("winken",)}, {"en": "Hi!"})
    assert IntentMatcher([cmd], language="de").match("Winken!").reply == "Hi!"


def test_commands_from_config():
    commands = commands_from_config(
        {
            "wave": {
                "phrases": {"en": ["wave", "say hi"], "zh": ["挥手"]},
                "reply": {"en": "Hi!"},
                "motion": "wave",
                "preempt": False,
            },
            "shush": {"phrases": ["be quiet"], "stop": True},
        }
    )
    matcher = IntentMatcher(commands)
    assert matcher.match("Say hi!").command.motion == "wave"
    assert not matcher.match("wave").command.preempt
    assert matcher.match("be quiet").command.stop
    assert IntentMatcher(commands, language="zh").match("挥手").command.name == "wave"


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"wave": "x"}, r"commands.wave: must be a table"),
        ({"wave": {"phrases": []}}, r"commands.wave.phrases: .*has no phrases"),
        ({"wave": {"phrases": 7}}, r"commands.wave.phrases: must be"),
        ({"wave": {"phrases": {"en": "wave"}}}, r"commands.wave.phrases.en: must be a list"),
        ({"wave": {"phrases": ["wave"], "motion": 3}}, r"commands.wave.motion: must be"),
        ({"wave": {"phrases": ["wave"], "preempt": "yes"}}, r"commands.wave.preempt: must be true or false"),
        ({"wave": {"phrases": ["wave"], "colour": "red"}}, r"commands.wave.colour: unknown key"),
        ({"wave": {"phrases": ["?!"]}}, r"commands.wave.phrases: .*empty after normalisation"),
        ({"wave": {"phrases": ["wave"], "reply": 5}}, r"commands.wave.reply: must be"),
    ],
)
def test_config_errors_name_file_and_key(table, message):
    with pytest.raises(ConfigError, match=message) as info:
        commands_from_config(table, source="babi.toml")
    assert "babi.toml" in str(info.value)


@given(st.text(max_size=80))
def test_any_text_gives_an_intent(text):
    for matcher in (EN, ZH):
        intent = matcher.match(text)
        assert intent.kind in ("command", "chat")
        assert (intent.command is None) == (intent.kind == "chat")
        assert intent.text == normalize_text(text)
        if intent.phrase is not None:
            assert intent.phrase in intent.text


@given(
    st.sampled_from(["open", "dance", "sing", "spin", "come here"]),
    st.sampled_from(["", "babi ", "hey ", "now "]),
    st.sampled_from(["", " please", " now", "!"]),
)
def test_phrase_in_any_frame_matches(phrase, before, after):
    assert EN.match(before + phrase + after).kind == "command"


@pytest.mark.parametrize(
    "text, negates",
    [
        ("you should not turn around", True),
        ("please do not open", True),
        ("don't", True),
        ("i never sing", True),
        ("not dance", True),
        ("不要跳舞", True),
        # The free recognizer hears "nod" as "not": a bare "not" before no command is none.
        ("not please", False),
        ("can you not", False),
        ("open up please", False),
        ("is the shop open today", False),
        ("", False),
    ],
)
def test_negates_finds_negation_words_and_negated_phrases(text: str, negates: bool) -> None:
    assert IntentMatcher(DEFAULT_COMMANDS).negates(text) is negates
