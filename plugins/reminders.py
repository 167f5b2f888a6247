"""Built-in skill: reminders, timers, alarms and the schedule (thesis 4.2(2): "scheduling
of works, schedule reminders"), in English and Chinese.

"remind me to call mom at 5 pm", "set a timer for 3 minutes", "wake me up at 7", "what's
on my schedule tomorrow", "add dentist on Friday at 3", "what are my reminders", "cancel
the timer"; "提醒我下午5点给妈妈打电话", "设一个3分钟的计时器", "明天早上7点叫醒我",
"明天有什么安排", "添加日程星期五下午3点看牙医", "我有哪些提醒", "取消计时器".

Which action an utterance asks for is told by its words (the tables below); the time in
it is parsed by Duckling (`babi.secretary.when`), never by a pattern here. Items live in
the agenda (`babi.secretary.store`, SQLite in the state dir), so they survive restarts;
one due while the daemon was down is announced when it starts. At the due time BaBi
speaks, shows its face and, when the body is open, plays the ``attention`` motion
(``open_body = true`` lets a closed body open first).

A time that cannot be read gets a question ("When should I remind you?"), a day without
an hour gets "At what time?", a time already gone gets "That time has passed."

Config ``[plugins.reminders]``: ``timezone`` (empty: the host's), ``open_body`` (false),
``question_timeout_s`` (20), ``poll_s`` (30: how often the agenda file is re-read for
changes another process made, such as `babi reminders cancel`).
"""

from __future__ import annotations

import asyncio
import logging
import re
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from babi.intents import Intent, normalize_text
from babi.pipeline.announce import SkillHost
from babi.pipeline.followup import FollowUp, SkillAnswer
from babi.plugins import PluginContext
from babi.secretary import speech as say
from babi.secretary.store import AsyncAgenda, Item, agenda_path
from babi.secretary.when import Found, TimeParser

log = logging.getLogger(__name__)

# --- what the utterance asks for, by its words (normalised text) ---------------------

ACTIONS: dict[str, list[tuple[str, re.Pattern[str]]]] = {
    "en": [
        (
            "cancel",
            re.compile(
                r"^(?:please |babi )*(?:cancel|delete|remove|turn off|clear)\b.*\b(?:reminders?|timers?|alarms?|appointments?|events?|schedule)\b"
            ),
        ),
        (
            "list",
            re.compile(
                r"\b(?:what|which|list|show|read|tell me)\b.*\b(?:reminders|timers|alarms)\b|\b(?:any|my) (?:reminders|timers|alarms)\b"
            ),
        ),
        ("event", re.compile(r"^(?:please |babi )*(?:add|put|schedule|note)\b")),
        (
            "schedule",
            re.compile(
                r"\bwhat(?:'s| is| do i have)? on my (?:schedule|agenda|calendar)\b|\bmy (?:schedule|agenda|calendar)\b|\bwhat do i have (?:on|today|tomorrow|this)\b"
            ),
        ),
        ("timer", re.compile(r"\btimer\b|\bcount ?down\b")),
        ("alarm", re.compile(r"\bwake me\b|\balarm\b")),
        ("reminder", re.compile(r"\bremind me\b")),
    ],
    "zh": [
        ("cancel", re.compile(r"^(?:请|波比)*(?:取消|删除|删掉|关掉|关闭|去掉).*(?:提醒|计时|定时|闹钟|日程|安排)")),
        (
            "list",
            re.compile(
                r"(?:哪些|什么|几个|多少|查看|看看|列出).*(?:提醒|计时器|定时器|闹钟)|(?:提醒|计时器|定时器|闹钟)(?:列表|有哪些|有几个)"
            ),
        ),
        (
            "event",
            re.compile(r"^(?:请|波比)*(?:添加|加上|加入|记下|记一下|安排一下)|(?:日程|日历)(?:里|上|中)?(?:加|添|记)"),
        ),
        ("schedule", re.compile(r"(?:什么|啥|哪些)安排|日程|行程|日历")),
        ("timer", re.compile(r"计时|定时|倒计时")),
        ("alarm", re.compile(r"叫醒我|闹钟|叫我起床")),
        ("reminder", re.compile(r"提醒我")),
    ],
}

# What is left of "remind me to call mom at 5 pm" once the time is gone: the trigger words.
_TASK_NOISE = {
    "en": re.compile(
        r"^(?:(?:please|babi|hey|ok|okay)\s+)*(?:remind me|add|put|schedule|note|set an? alarm|wake me up|wake me)"
        r"(?:\s+(?:to|that|about|of|for))?\s+|\s+(?:to|on|in|into) my (?:schedule|agenda|calendar)\b|\s+please$|^(?:to|that|about|of)\s+"
    ),
    "zh": re.compile(
        r"^(?:请|波比)*|提醒我|(?:添加|加上|加入|记下|记一下|安排一下)(?:日程|日历)?|(?:在|往)?(?:日程|日历)(?:里|上|中)?(?:加上|添加|记下)?|[要去]$|^[要去在]|[吧哦啊呀。!?,]+$"
    ),
}
_ALL = {"en": re.compile(r"\ball\b|\bevery\b"), "zh": re.compile(r"所有|全部")}
_ID = re.compile(r"\b(\d+)\b")
_KIND_WORDS = {
    "en": [
        ("timer", r"\btimers?\b"),
        ("alarm", r"\balarms?\b"),
        ("event", r"\b(?:appointments?|events?|schedule)\b"),
        ("reminder", r"\breminders?\b"),
    ],
    "zh": [("timer", r"计时|定时"), ("alarm", r"闹钟"), ("event", r"日程|安排"), ("reminder", r"提醒")],
}
_MORNING = {
    "en": re.compile(r"\b(?:am|a m|morning|tonight|pm|p m|evening|afternoon|noon|midnight)\b"),
    "zh": re.compile(r"早上|上午|凌晨|下午|晚上|中午|傍晚|夜里"),
}
YES = {
    "en": re.compile(r"^(?:yes|yeah|yep|yup|sure|ok|okay|please do|do it|send it|go ahead|correct|right)\b"),
    "zh": re.compile(r"^(?:是|是的|对|对的|好|好的|可以|行|发吧|发送|确定|嗯)"),
}

TEXTS: dict[str, dict[str, str]] = {
    "en": {
        "set_reminder": "Okay, I will remind you to {task} {when}.",
        "set_event": "Added {task} {when}.",
        "set_alarm": "Alarm set for {when}.",
        "set_timer": "Timer set for {length}.",
        "ask_when": "When should I remind you to {task}?",
        "ask_when_event": "When is {task}?",
        "ask_hour": "At what time {day}?",
        "ask_what": "What should I remind you about?",
        "ask_length": "For how long?",
        "ask_alarm": "What time should I wake you?",
        "past": "That time has passed.",
        "unclear": "Sorry, I still could not tell the time. Please try again, for example: at 5 pm.",
        "due_reminder": "Reminder: {task}.",
        "due_event": "It is time for {task}.",
        "due_alarm": "Wake up! It is {clock}.",
        "due_timer": "Your {length} timer is done!",
        "missed_one": "While I was off, this was due {when}: {what}.",
        "missed_many": "While I was off, {n} things were due: {what}.",
        "none": "You have no {kinds}.",
        "list": "You have {n} {kinds}: {items}.",
        "nothing_on": "Nothing on your schedule {day}.",
        "schedule": "{Day} you have: {items}.",
        "cancelled": "Cancelled the {kind} {what}.",
        "cancelled_n": "Cancelled {n} {kinds}.",
        "no_match": "I found no {kind} like that.",
        "cancel_all": "You have {n} {kinds}: {items}. Cancel all of them?",
        "kept": "Okay, I kept them.",
        "more": "and {n} more",
    },
    "zh": {
        "set_reminder": "好的,我会在{when}提醒你{task}。",
        "set_event": "已添加:{when}{task}。",
        "set_alarm": "闹钟定在{when}。",
        "set_timer": "好的,计时{length}。",
        "ask_when": "什么时候提醒你{task}?",
        "ask_when_event": "{task}是什么时候?",
        "ask_hour": "{day}几点?",
        "ask_what": "要提醒你什么?",
        "ask_length": "计时多长时间?",
        "ask_alarm": "几点叫醒你?",
        "past": "那个时间已经过去了。",
        "unclear": "对不起,我还是没听懂时间。请再说一次,比如:下午5点。",
        "due_reminder": "提醒:{task}。",
        "due_event": "{task}的时间到了。",
        "due_alarm": "起床啦!现在是{clock}。",
        "due_timer": "{length}的计时到了!",
        "missed_one": "我关机的时候,{when}有一件事:{what}。",
        "missed_many": "我关机的时候,有{n}件事到期了:{what}。",
        "none": "你没有{kinds}。",
        "list": "你有{n}个{kinds}:{items}。",
        "nothing_on": "{day}没有安排。",
        "schedule": "{Day}的安排:{items}。",
        "cancelled": "已取消{kind}:{what}。",
        "cancelled_n": "已取消{n}个{kinds}。",
        "no_match": "我没有找到这样的{kind}。",
        "cancel_all": "你有{n}个{kinds}:{items}。全部取消吗?",
        "kept": "好的,都保留了。",
        "more": "还有{n}个",
    },
}
KIND_NAMES = {
    "en": {
        "reminder": ("reminder", "reminders"),
        "timer": ("timer", "timers"),
        "alarm": ("alarm", "alarms"),
        "event": ("appointment", "appointments"),
        None: ("item", "reminders, timers or alarms"),
    },
    "zh": {
        "reminder": ("提醒", "提醒"),
        "timer": ("计时器", "计时器"),
        "alarm": ("闹钟", "闹钟"),
        "event": ("日程", "日程"),
        None: ("提醒", "提醒、计时器或闹钟"),
    },
}
SPOKEN_ITEMS = 5


def _t(language: str, key: str, **fields: Any) -> str:
    table = TEXTS.get(language, TEXTS["en"])
    return table[key].format(**fields)


@dataclass(frozen=True, slots=True)
class Settings:
    timezone: str = ""
    open_body: bool = False
    question_timeout_s: float = 20.0
    poll_s: float = 30.0

    @classmethod
    def from_mapping(cls, table: dict[str, Any]) -> Settings:
        unknown = set(table) - {"timezone", "open_body", "question_timeout_s", "poll_s"}
        if unknown:
            raise TypeError(f"plugins.reminders: unknown key(s) {', '.join(sorted(unknown))}")
        settings = cls(**table)
        if not isinstance(settings.timezone, str) or not isinstance(settings.open_body, bool):
            raise TypeError("plugins.reminders: timezone must be a string and open_body true or false")
        for key in ("question_timeout_s", "poll_s"):
            value = getattr(settings, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
                raise TypeError(f"plugins.reminders.{key} must be a number > 0, got {value!r}")
        return settings


class Reminders:
    """The skill: understands the requests, keeps the agenda, announces what falls due."""

    name = "reminders"

    def __init__(self, settings: Settings, *, clock: Callable[[], float] = time.time) -> None:
        self.settings = settings
        self.clock = clock
        self.parser = TimeParser(settings.timezone or None)
        self.agenda: AsyncAgenda | None = None
        self.host: SkillHost | None = None
        self._wake = asyncio.Event()
        self.fired = 0
        self.missed = 0
        self._next: Item | None = None

    # --- lifecycle -------------------------------------------------------------------

    async def start(self, host: SkillHost) -> None:
        self.host = host
        self.agenda = await AsyncAgenda(agenda_path(host.state_dir), clock=self.clock).open()
        self.parser.parse("in 1 minute", "en")  # Duckling's first parse is the slow one
        await self._announce_missed()
        self._next = await self.agenda.next_due()
        host.spawn(self._run(), "reminders-due")

    async def stop(self) -> None:
        if self.agenda is not None:
            await self.agenda.close()
            self.agenda = None

    def status(self) -> dict[str, Any]:
        item = self._next
        return {
            "next": item.as_dict() if item else None,
            "fired": self.fired,
            "missed_at_start": self.missed,
            "agenda": str(self.agenda.path) if self.agenda else None,
        }

    # --- requests --------------------------------------------------------------------

    def claims(self, text: str, intent: Intent) -> bool:
        return self._action(normalize_text(text), intent.language) is not None

    @staticmethod
    def _action(normalized: str, language: str) -> str | None:
        for action, pattern in ACTIONS.get(language, ACTIONS["en"]):
            if pattern.search(normalized):
                return action
        return None

    async def handle(self, text: str, intent: Intent) -> SkillAnswer:
        language = intent.language if intent.language in TEXTS else "en"
        action = self._action(normalize_text(text), language)
        if action is None:
            return None
        handler: Callable[[str, str], Awaitable[SkillAnswer]] = getattr(self, f"_on_{action}")
        return await handler(text, language)

    async def _on_reminder(self, text: str, language: str) -> SkillAnswer:
        return await self._timed_item("reminder", text, language)

    async def _on_event(self, text: str, language: str) -> SkillAnswer:
        return await self._timed_item("event", text, language)

    async def _timed_item(self, kind: str, text: str, language: str) -> SkillAnswer:
        now = self._now()
        found = self._moment(text, language, now, prefer="day")
        task = self._task(text, found, language)
        if not task:
            if kind == "event":
                return None
            return self._ask(
                _t(language, "ask_what"),
                language,
                lambda answer, lang: self._timed_item(kind, f"{answer} {text}", language),
            )
        return await self._at(kind, task, found, language, now, retry=True)

    async def _at(
        self, kind: str, task: str, found: Found | None, language: str, now: datetime, *, retry: bool
    ) -> SkillAnswer:
        if found is None or found.at is None:
            question = _t(language, "ask_when_event" if kind == "event" else "ask_when", task=task)
            return self._retry_time(question, kind, task, language, retry)
        moment = found.at
        if not found.has_time_of_day and kind != "event":
            day = say.day(moment, now, language)
            midnight = moment.replace(hour=0, minute=0, second=0, microsecond=0)

            async def hour(answer: str, intent: Intent) -> SkillAnswer:
                at = self._moment(answer, language, midnight, prefer="day")
                if at is None or at.at is None or not at.has_time_of_day:
                    return _t(language, "unclear")
                return await self._store(kind, task, at.at, language)

            return self._ask(_t(language, "ask_hour", day=day), language, hour)
        return await self._store(kind, task, moment, language)

    def _retry_time(self, question: str, kind: str, task: str, language: str, retry: bool) -> SkillAnswer:
        if not retry:
            return _t(language, "unclear")

        async def answer(reply: str, intent: Intent) -> SkillAnswer:
            now = self._now()
            return await self._at(
                kind, task, self._moment(reply, language, now, prefer="day"), language, now, retry=False
            )

        return self._ask(question, language, answer)

    async def _store(self, kind: str, task: str, moment: datetime, language: str) -> str:
        now = self._now()
        if moment.timestamp() <= now.timestamp():
            return _t(language, "past")
        item = await self._agenda.add(kind, task, moment.timestamp(), language=language)
        self._changed()
        when = say.when(moment, now, language)
        if kind == "alarm":
            return _t(language, "set_alarm", when=when)
        if kind == "event":
            return _t(language, "set_event", task=item.text, when=when)
        return _t(language, "set_reminder", task=item.text, when=when)

    async def _on_timer(self, text: str, language: str) -> SkillAnswer:
        now = self._now()
        span = self._length(text, language, now)
        if span is None:

            async def answer(reply: str, intent: Intent) -> SkillAnswer:
                again = self._length(reply, language, self._now())
                return await self._timer(again, language) if again else _t(language, "unclear")

            return self._ask(_t(language, "ask_length"), language, answer)
        return await self._timer(span, language)

    async def _timer(self, span: timedelta, language: str) -> str:
        if span.total_seconds() <= 0:
            return _t(language, "past")
        label = say.length(span, language)
        await self._agenda.add("timer", label, self.clock() + span.total_seconds(), language=language)
        self._changed()
        return _t(language, "set_timer", length=label)

    async def _on_alarm(self, text: str, language: str) -> SkillAnswer:
        now = self._now()
        found = self._moment(text, language, now, prefer="morning")
        if found is None or found.at is None or not found.has_time_of_day:

            async def answer(reply: str, intent: Intent) -> SkillAnswer:
                again = self._moment(reply, language, self._now(), prefer="morning")
                if again is None or again.at is None or not again.has_time_of_day:
                    return _t(language, "unclear")
                return await self._store("alarm", say.clock(again.at, language), again.at, language)

            return self._ask(_t(language, "ask_alarm"), language, answer)
        return await self._store("alarm", say.clock(found.at, language), found.at, language)

    async def _on_list(self, text: str, language: str) -> SkillAnswer:
        kind = self._kind(normalize_text(text), language)
        items = await self._agenda.pending(kind=kind, limit=100)
        singular, plural = KIND_NAMES[language][kind]
        if not items:
            return _t(language, "none", kinds=plural)
        return _t(
            language,
            "list",
            n=len(items),
            kinds=singular if len(items) == 1 else plural,
            items=self._spoken(items, language),
        )

    async def _on_schedule(self, text: str, language: str) -> SkillAnswer:
        now = self._now()
        found = self._moment(text, language, now, prefer="day")
        day = found.at if found is not None and found.at is not None else now
        start = day.replace(hour=0, minute=0, second=0, microsecond=0)
        end = start + timedelta(days=1)
        if start.date() == now.date():
            start = now
        items = await self._agenda.between(start.timestamp(), end.timestamp(), limit=50)
        name = say.day(day, now, language)
        if not items:
            return _t(language, "nothing_on", day=name)
        capital = name[:1].upper() + name[1:]
        return _t(language, "schedule", Day=capital, items=self._spoken(items, language, clock_only=True))

    async def _on_cancel(self, text: str, language: str) -> SkillAnswer:
        normalized = normalize_text(text)
        kind = self._kind(normalized, language)
        number = _ID.search(normalized)
        if number:
            found = await self._agenda.get(int(number.group(1)))
            items = [found] if found and found.state == "pending" and kind in (None, found.kind) else []
        else:
            words = tuple(self._filter_words(normalized, language))
            items = await self._agenda.find(kind=kind, words=words, limit=1000)
        singular, plural = KIND_NAMES[language][kind]
        if not items:
            return _t(language, "no_match", kind=singular)
        if len(items) == 1 or _ALL[language].search(normalized):
            for item in items:
                await self._agenda.cancel(item.id)
            self._changed()
            if len(items) == 1:
                item = items[0]
                return _t(language, "cancelled", kind=KIND_NAMES[language][item.kind][0], what=item.text)
            return _t(language, "cancelled_n", n=len(items), kinds=plural)

        async def confirm(answer: str, intent: Intent) -> SkillAnswer:
            if not YES.get(language, YES["en"]).search(normalize_text(answer)):
                return _t(language, "kept")
            for item in items:
                try:
                    await self._agenda.cancel(item.id)
                except Exception:
                    continue
            self._changed()
            return _t(language, "cancelled_n", n=len(items), kinds=plural)

        question = _t(language, "cancel_all", n=len(items), kinds=plural, items=self._spoken(items, language))
        return self._ask(question, language, confirm)

    # --- due items -------------------------------------------------------------------

    async def _run(self) -> None:
        """Sleep until the next item is due, claim it, announce it; adds and cancels wake it."""
        agenda = self._agenda
        while True:
            self._wake.clear()
            item = await agenda.next_due()
            self._next = item
            delay = self.settings.poll_s if item is None else item.due - self.clock()
            if delay > 0:
                try:
                    async with asyncio.timeout(min(delay, self.settings.poll_s)):
                        await self._wake.wait()
                except TimeoutError:
                    pass
                continue
            assert item is not None
            if await agenda.claim(item.id):
                await self._fire(item)

    async def _fire(self, item: Item) -> None:
        self.fired += 1
        language = item.language if item.language in TEXTS else "en"
        moment = datetime.fromtimestamp(item.due, self.parser.tz)
        if item.kind == "timer":
            text = _t(language, "due_timer", length=item.text)
        elif item.kind == "alarm":
            text = _t(language, "due_alarm", clock=say.clock(moment, language))
        elif item.kind == "event":
            text = _t(language, "due_event", task=item.text)
        else:
            text = _t(language, "due_reminder", task=item.text)
        await self._host.announce(text, language=language, emotion="surprise", open_body=self.settings.open_body)

    async def _announce_missed(self) -> None:
        """What fell due while the daemon was down, said once, per language."""
        overdue = await self._agenda.overdue(self.clock(), limit=1000)
        claimed = [item for item in overdue if await self._agenda.claim(item.id, late=True)]
        self.missed = len(claimed)
        now = self._now()
        for language in dict.fromkeys(i.language for i in claimed):
            mine = [i for i in claimed if i.language == language]
            lang = language if language in TEXTS else "en"
            if len(mine) == 1:
                item = mine[0]
                moment = datetime.fromtimestamp(item.due, self.parser.tz)
                text = _t(lang, "missed_one", when=say.when(moment, now, lang), what=self._what(item, lang))
            else:
                text = _t(lang, "missed_many", n=len(mine), what=self._spoken(mine, lang))
            await self._host.announce(text, language=lang, emotion="surprise", open_body=self.settings.open_body)

    # --- helpers ---------------------------------------------------------------------

    @property
    def _agenda(self) -> AsyncAgenda:
        if self.agenda is None:
            raise RuntimeError("the reminders skill is not started")
        return self.agenda

    @property
    def _host(self) -> SkillHost:
        if self.host is None:
            raise RuntimeError("the reminders skill is not started")
        return self.host

    def _now(self) -> datetime:
        return datetime.fromtimestamp(self.clock(), self.parser.tz)

    def _changed(self) -> None:
        self._wake.set()

    def _ask(
        self, question: str, language: str, on_answer: Callable[[str, Intent], Awaitable[SkillAnswer]]
    ) -> FollowUp:
        async def answer(text: str, intent: Intent) -> SkillAnswer:
            if self._action(normalize_text(text), intent.language) not in (None, "reminder", "timer", "alarm", "event"):
                return None  # a new request, not an answer
            return await on_answer(text, intent)

        return FollowUp(question, answer, timeout_s=self.settings.question_timeout_s)

    def _moment(self, text: str, language: str, now: datetime, *, prefer: str) -> Found | None:
        """The first time in `text`; a bare hour ("at 3") means the afternoon for an
        appointment and the morning for an alarm, as people mean it."""
        found = next((f for f in self.parser.parse(text, language, now) if f.at is not None or f.duration), None)
        if found is None:
            return None
        if found.at is None and found.duration is not None:
            return Found(found.start, found.end, at=now + found.duration, grain="second")
        assert found.at is not None
        if found.at <= now and found.has_time_of_day:
            # "at 7" said at 7:39 reads as today 7:00; a clock time not yet gone is meant.
            ahead = next((t for t in found.later if t > now), None)
            if ahead is not None and ahead - now <= timedelta(days=1):
                found = Found(found.start, found.end, at=ahead, grain=found.grain)
        assert found.at is not None
        said = text[found.start : found.end]
        marked = _MORNING.get(language, _MORNING["en"]).search(normalize_text(said))
        if found.grain in ("hour", "minute") and not marked:
            hour = found.at.hour
            if prefer == "day" and 1 <= hour <= 6:
                return Found(found.start, found.end, at=found.at + timedelta(hours=12), grain=found.grain)
            if prefer == "morning" and 13 <= hour <= 23 and found.at - timedelta(hours=12) <= now:
                return Found(found.start, found.end, at=found.at + timedelta(hours=12), grain=found.grain)
        return found

    def _length(self, text: str, language: str, now: datetime) -> timedelta | None:
        for found in self.parser.parse(text, language, now):
            if found.duration is not None:
                return found.duration
            if found.at is not None and found.grain in ("second", "minute") and found.at > now:
                return found.at - now
        return None

    @staticmethod
    def _task(text: str, found: Found | None, language: str) -> str:
        rest = text if found is None else f"{text[: found.start]} {text[found.end :]}"
        noise = _TASK_NOISE.get(language, _TASK_NOISE["en"])
        if language == "zh":
            task = normalize_text(rest).replace(" ", "")
            for _ in range(3):
                task = noise.sub("", task)
            return task
        task = normalize_text(rest)
        for _ in range(3):
            task = noise.sub(" ", f"{task}").strip()
        return " ".join(task.split())

    @staticmethod
    def _kind(normalized: str, language: str) -> str | None:
        for kind, pattern in _KIND_WORDS.get(language, _KIND_WORDS["en"]):
            if re.search(pattern, normalized):
                return kind
        return None

    @staticmethod
    def _filter_words(normalized: str, language: str) -> list[str]:
        if language == "zh":
            rest = re.sub(
                r"^(?:请|波比)*(?:取消|删除|删掉|关掉|关闭|去掉)|的?(?:提醒|计时器|定时器|闹钟|日程|安排)|所有|全部|我的",
                "",
                normalized,
            )
            return [rest] if rest else []
        stop = {
            "cancel",
            "delete",
            "remove",
            "turn",
            "off",
            "clear",
            "the",
            "my",
            "a",
            "an",
            "to",
            "about",
            "for",
            "please",
            "babi",
            "all",
            "of",
            "reminder",
            "reminders",
            "timer",
            "timers",
            "alarm",
            "alarms",
            "appointment",
            "appointments",
            "event",
            "events",
            "schedule",
            "from",
            "on",
        }
        return [w for w in normalized.split() if w not in stop]

    def _what(self, item: Item, language: str) -> str:
        if item.kind == "timer":
            return f"{item.text}计时" if language == "zh" else f"{item.text} timer"
        if item.kind == "alarm":
            return "闹钟" if language == "zh" else "alarm"
        return item.text

    def _spoken(self, items: list[Item], language: str, *, clock_only: bool = False) -> str:
        now = self._now()
        parts = []
        for item in items[:SPOKEN_ITEMS]:
            moment = datetime.fromtimestamp(item.due, self.parser.tz)
            at = say.clock(moment, language) if clock_only else say.when(moment, now, language)
            parts.append(
                f"{at} {self._what(item, language)}" if language == "zh" else f"{self._what(item, language)} {at}"
            )
        if len(items) > SPOKEN_ITEMS:
            parts.append(_t(language, "more", n=len(items) - SPOKEN_ITEMS))
        return (";" if language == "zh" else "; ").join(parts)


def setup(ctx: PluginContext) -> None:
    ctx.add_motion_file(Path(__file__).with_name("reminders.toml"))
    ctx.add_skill(Reminders(Settings.from_mapping(dict(ctx.settings))))
