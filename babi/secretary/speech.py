"""Saying times and lengths of time the way people do, in English and Chinese."""

from __future__ import annotations

from datetime import datetime, timedelta

DAYS_EN = ("Monday", "Tuesday", "Wednesday", "Thursday", "Friday", "Saturday", "Sunday")
MONTHS_EN = (
    "January",
    "February",
    "March",
    "April",
    "May",
    "June",
    "July",
    "August",
    "September",
    "October",
    "November",
    "December",
)
DAYS_ZH = "一二三四五六日"


def clock(moment: datetime, language: str) -> str:
    """5:00 PM / 下午5:00."""
    if language == "zh":
        hour = moment.hour
        part = (
            "凌晨"
            if hour < 5
            else "早上"
            if hour < 9
            else "上午"
            if hour < 12
            else "中午"
            if hour < 13
            else "下午"
            if hour < 18
            else "晚上"
        )
        twelve = hour if hour <= 12 else hour - 12
        return f"{part}{twelve}:{moment.minute:02d}"
    return f"{moment.hour % 12 or 12}:{moment.minute:02d} {'AM' if moment.hour < 12 else 'PM'}"


def day(moment: datetime, now: datetime, language: str) -> str:
    """today / tomorrow / on Friday / on Friday, December 25 (and the Chinese forms)."""
    delta = (moment.date() - now.date()).days
    if language == "zh":
        if delta == 0:
            return "今天"
        if delta == 1:
            return "明天"
        if delta == -1:
            return "昨天"
        return f"{moment.month}月{moment.day}日星期{DAYS_ZH[moment.weekday()]}"
    if delta == 0:
        return "today"
    if delta == 1:
        return "tomorrow"
    if delta == -1:
        return "yesterday"
    if 1 < delta < 7:
        return f"on {DAYS_EN[moment.weekday()]}"
    return f"on {DAYS_EN[moment.weekday()]}, {MONTHS_EN[moment.month - 1]} {moment.day}"


def when(moment: datetime, now: datetime, language: str) -> str:
    """today at 5:00 PM / 今天下午5:00."""
    if language == "zh":
        return f"{day(moment, now, language)}{clock(moment, language)}"
    return f"{day(moment, now, language)} at {clock(moment, language)}"


def length(span: timedelta, language: str) -> str:
    """3 minutes / 1 hour 30 minutes / 3分钟."""
    seconds = max(0, round(span.total_seconds()))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    if language == "zh":
        parts = [f"{hours}小时" if hours else "", f"{minutes}分钟" if minutes else "", f"{secs}秒" if secs else ""]
        return "".join(parts) or "0秒"
    words = []
    for n, unit in ((hours, "hour"), (minutes, "minute"), (secs, "second")):
        if n:
            words.append(f"{n} {unit}{'' if n == 1 else 's'}")
    return " ".join(words) or "0 seconds"
