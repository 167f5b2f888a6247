"""The built-in responder holds the thesis' conversation (6.2) and its own small talk."""

from __future__ import annotations

import itertools
from datetime import datetime

import pytest

from babi.chat import BuiltinResponder, ChatBackend, Rule
from babi.chat.builtin import JOKES, JOKES_ZH

FIXED = datetime(2026, 12, 13, 15, 5)


@pytest.fixture
def bot() -> BuiltinResponder:
    return BuiltinResponder(clock=lambda: FIXED)


@pytest.mark.parametrize(
    ("text", "answer"),
    [
        ("Can I chat with you?", "Of course you can!"),
        ("Are you happy?", "I am very happy to meet you."),
        ("我能和你聊天吗!", "当然可以!"),
        ("你高兴吗?", "很高兴见到你。"),
        ("What time is it?", "It is 3:05 PM."),
        ("what's the date today", "Today is Sunday, December 13, 2026."),
        ("现在几点?", "现在是15点5分。"),
        ("今天星期几?", "今天是2026年12月13日,星期日。"),
    ],
)
async def test_exact_answers(bot, text, answer):
    assert await bot.reply(text, []) == answer


async def test_facts_name_greeting_and_unknown(bot):
    assert "straight line" in await bot.reply("What is Newton's first law?")
    assert "牛顿第一定律" in await bot.reply("牛顿第一定律是什么?")
    assert "BaBi" in await bot.reply("What is your name?")
    assert (await bot.reply("Hello!")).startswith("Hello")
    assert "recipe" in await bot.reply("How do I cook braised pork?")
    assert "don't know" in await bot.reply("Explain the Riemann hypothesis.")
    assert "不知道" in await bot.reply("黎曼猜想是什么")


async def test_greeting_does_not_shadow_a_question(bot):
    assert await bot.reply("Hello, what time is it?") == "It is 3:05 PM."


async def test_jokes_rotate_without_repeats(bot):
    told = [await bot.reply("Tell me a joke") for _ in range(len(JOKES))]
    assert sorted(told) == sorted(JOKES)
    assert all(a != b for a, b in itertools.pairwise(told))
    assert await bot.reply("说个笑话。") in JOKES_ZH


async def test_clock_is_read_at_each_answer():
    now = [datetime(2026, 1, 1, 9, 0)]
    bot = BuiltinResponder(clock=lambda: now[0])
    assert bot.answer("what time is it") == "It is 9:00 AM."
    now[0] = datetime(2026, 1, 1, 0, 30)
    assert bot.answer("what time is it") == "It is 12:30 AM."


def test_extra_rules_come_first_and_bad_rule_is_rejected():
    bot = BuiltinResponder(extra_rules=[Rule([r"\bare you happy\b"], ["Happier than a wheel on a hill!"])])
    assert bot.answer("ARE YOU HAPPY?!") == "Happier than a wheel on a hill!"
    with pytest.raises(ValueError):
        Rule([], ["x"])


def test_is_a_chat_backend(bot):
    assert isinstance(bot, ChatBackend)
    assert bot.name == "builtin"
