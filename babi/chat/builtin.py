"""The offline responder: BaBi's own small talk, the default backend and the fallback.

It holds the thesis' example conversation (6.2) and a little more (time, date, a few
facts, jokes) as a table of patterns and answers, so a plugin or a config file can add
rows without code. It never fails and never waits, which is what a fallback must be.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import datetime

from babi.chat.backend import Turn
from babi.intents import normalize_text
from babi.secretary.speech import DAYS_EN, DAYS_ZH, MONTHS_EN

__all__ = [
    "JOKES",
    "JOKES_ZH",
    "BuiltinResponder",
    "Rule",
    "RuleSkill",
    "clock_rules",
    "default_rules",
    "fact_rules",
    "greeting_rules",
    "joke_rules",
    "smalltalk_rules",
]

JOKES: tuple[str, ...] = (
    "Why did the little robot bring a pillow to school? It wanted to take a short power nap!",
    "I raced a snail today. I won, but only because the snail stopped to say hello to everyone.",
    "What does a robot eat for a snack? Micro-chips, with a side of byte-sized cookies!",
    "Why do I spin when I dance? Because my wheels love a good round of applause!",
    "Why was the phone so happy to become a robot? It finally had legs to go with its apps!",
    "What did the left wheel say to the right wheel? Let's stick together, we're going places!",
    "Why did the robot sit on the clock? It wanted to be on time for once!",
)

JOKES_ZH: tuple[str, ...] = (
    "为什么小机器人上课带枕头?因为它想充一会儿电!",
    "我和蜗牛赛跑,我赢了,因为蜗牛一路停下来跟大家打招呼。",
    "为什么我跳舞的时候转圈?因为我的轮子最喜欢掌声了!",
)


def _fields(now: datetime) -> dict[str, object]:
    hour12 = now.hour % 12 or 12
    return {
        "time": f"{hour12}:{now.minute:02d} {'AM' if now.hour < 12 else 'PM'}",
        "weekday": DAYS_EN[now.weekday()],
        "month": MONTHS_EN[now.month - 1],
        "day": now.day,
        "year": now.year,
        "hour24": now.hour,
        "minute": now.minute,
        "month_num": now.month,
        "weekday_zh": DAYS_ZH[now.weekday()],
    }


@dataclass(slots=True)
class Rule:
    """A row of the table: if any pattern is found in the normalised text, answer.

    Answers rotate (jokes are not told twice in a row); ``{time}``, ``{weekday}``,
    ``{month}``, ``{day}``, ``{year}``, ``{hour24}``, ``{minute}``, ``{month_num}`` and
    ``{weekday_zh}`` are filled from the responder's clock.
    """

    patterns: Sequence[str]
    answers: Sequence[str]
    _regex: re.Pattern[str] = field(init=False, repr=False)
    _cycle: Iterator[str] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.patterns or not self.answers:
            raise ValueError("a rule needs at least one pattern and one answer")
        self._regex = re.compile("|".join(f"(?:{p})" for p in self.patterns))
        self._cycle = itertools.cycle(self.answers)

    def matches(self, normalized: str) -> bool:
        return self._regex.search(normalized) is not None

    def answer(self, now: datetime) -> str:
        return next(self._cycle).format(**_fields(now))


def smalltalk_rules() -> list[Rule]:
    """The thesis' example small talk (6.2), who BaBi is, and manners."""
    return [
        Rule([r"\bcan i (?:chat|talk) (?:with|to) you\b", r"\bcan we (?:chat|talk)\b"], ["Of course you can!"]),
        Rule([r"我能和你聊天吗", r"能.*聊天吗", r"可以.*聊天吗"], ["当然可以!"]),
        Rule([r"\bare you happy\b", r"\bhow are you\b", r"\bhow do you feel\b"], ["I am very happy to meet you."]),
        Rule([r"你高兴吗", r"你开心吗", r"你好吗"], ["很高兴见到你。"]),
        Rule(
            [r"\bwhat(?:'s| is) your name\b", r"\bwho are you\b", r"\bwhat are you\b"],
            ["I am BaBi, a little robot that lives in a box. Say open and I come out to play!"],
        ),
        Rule([r"你叫什么", r"你是谁"], ["我叫波比,是一个住在盒子里的小机器人。"]),
        Rule([r"\bhow old are you\b"], ["I am still a young robot, but I learn something new every day."]),
        Rule(
            [r"\bi hate you\b", r"\byou(?: are|'re) (?:stupid|dumb|useless)\b", r"\bshut up\b", r"\bbad robot\b"],
            ["That makes me angry! Please be kind to me."],
        ),
        Rule([r"我讨厌你", r"你(?:真|好)?笨", r"闭嘴", r"坏机器人"], ["我生气了!请对我好一点。"]),
        Rule(
            [r"\bguess what\b", r"\bi have a surprise\b", r"\bi can fly\b", r"\bi won\b"],
            ["Wow, really? Tell me more!"],
        ),
        Rule([r"你猜怎么着", r"告诉你一个秘密", r"我会飞", r"我赢了"], ["哇,真的吗?快告诉我!"]),
        Rule([r"\bthank(?:s| you)\b", r"谢谢"], ["You're welcome!"]),
        Rule([r"\bgood ?bye\b", r"\bbye\b", r"\bsee you\b", r"再见"], ["Goodbye! Come and play again soon."]),
    ]


def joke_rules() -> list[Rule]:
    return [
        Rule([r"\bjoke\b", r"\bmake me laugh\b", r"\bsomething funny\b"], JOKES),
        Rule([r"笑话"], JOKES_ZH),
    ]


def clock_rules() -> list[Rule]:
    """The time and the date, from the responder's clock."""
    return [
        Rule(
            [r"\bwhat time is it\b", r"\bwhat's the time\b", r"\bwhat is the time\b", r"\btell me the time\b"],
            ["It is {time}."],
        ),
        Rule([r"几点", r"什么时间"], ["现在是{hour24}点{minute}分。"]),
        Rule(
            [
                r"\bwhat day is (?:it|today)\b",
                r"\bwhat(?:'s| is) (?:the|today's) date\b",
                r"\bwhat is today\b",
                r"\bwhich day\b",
            ],
            ["Today is {weekday}, {month} {day}, {year}."],
        ),
        Rule([r"几号", r"星期几", r"什么日子"], ["今天是{year}年{month_num}月{day}日,星期{weekday_zh}。"]),
    ]


def fact_rules() -> list[Rule]:
    """A few facts (thesis 6.2 asks about Newton's first law and cooking)."""
    return [
        Rule(
            [r"\bnewton'?s first law\b", r"\bfirst law of motion\b", r"\blaw of inertia\b"],
            [
                "Newton's first law says that a thing keeps still, or keeps moving in a straight "
                "line at the same speed, until a force pushes or pulls it."
            ],
        ),
        Rule([r"牛顿第一定律", r"惯性定律"], ["牛顿第一定律说:任何物体在不受外力时,总保持静止或匀速直线运动的状态。"]),
        Rule(
            [r"\bwhy is the sky blue\b"],
            [
                "Sunlight bumps into the air, and blue light gets scattered the most, "
                "so blue comes at us from all over the sky."
            ],
        ),
        Rule(
            [r"\bhow (?:far|far away) is the moon\b"],
            ["The Moon is about three hundred and eighty-four thousand kilometres away."],
        ),
        Rule([r"\bhow many legs (?:does|do) (?:a )?spiders? have\b"], ["A spider has eight legs."]),
        Rule(
            [r"\bhow (?:do (?:i|you)|to) cook\b", r"\brecipe\b"],
            ["I can't cook, I only have wheels! Ask a grown-up to find a recipe with you."],
        ),
        Rule([r"怎么做", r"菜谱"], ["我不会做饭,我只有轮子!请大人和你一起找一份菜谱吧。"]),
    ]


def greeting_rules() -> list[Rule]:
    """Last, so that "hello, what time is it" tells the time."""
    return [
        Rule(
            [r"^(?:hi|hello|hey|good (?:morning|afternoon|evening))\b", r"^你好", r"^嗨"],
            ["Hello! It is nice to see you.", "Hi there! Do you want me to sing or dance?"],
        ),
    ]


def default_rules() -> list[Rule]:
    """A fresh copy of the built-in table (fresh, because each rule keeps its rotation)."""
    return [*smalltalk_rules(), *joke_rules(), *fact_rules(), *clock_rules(), *greeting_rules()]


class BuiltinResponder:
    """Answers from the rule table (config ``chat.backend = "builtin"``).

    `clock` is injectable so tests and the emulator can fix the time; `rules` replace
    the default table, `extra_rules` are tried before it.
    """

    name = "builtin"

    def __init__(
        self,
        *,
        clock: Callable[[], datetime] = datetime.now,
        rules: Sequence[Rule] | None = None,
        extra_rules: Sequence[Rule] = (),
    ) -> None:
        self._clock = clock
        self.rules: list[Rule] = [*extra_rules, *(rules if rules is not None else default_rules())]

    def answer(self, text: str) -> str:
        normalized = normalize_text(text)
        for rule in self.rules:
            if rule.matches(normalized):
                return rule.answer(self._clock())
        if re.search(r"[\u4e00-\u9fff]", normalized):
            return "这个我还不知道,我们聊点别的吧!"
        return "Hmm, I don't know that one yet. Can you ask me something else?"

    async def reply(self, text: str, history: Sequence[Turn] = ()) -> str:
        return self.answer(text)

    async def aclose(self) -> None:
        return None

    def __repr__(self) -> str:
        return f"BuiltinResponder(rules={len(self.rules)})"


class RuleSkill:
    """Rows of the table as a skill, so a plugin answers them before any chat backend
    (an LLM does not know the time, and jokes should stay BaBi's own)."""

    def __init__(self, name: str, rules: Sequence[Rule], *, clock: Callable[[], datetime] = datetime.now) -> None:
        self.name = name
        self.rules = list(rules)
        self._clock = clock

    async def handle(self, text: str, intent: object) -> str | None:
        normalized = normalize_text(text)
        for rule in self.rules:
            if rule.matches(normalized):
                return rule.answer(self._clock())
        return None
