"""Times and durations in what people say, in English and Chinese, by Duckling.

Both parsers the team looked at first handle English ("at 5 pm", "tomorrow at 7", "in 10
minutes") but neither handles Chinese clock times: dateparser 1.5 parses "10分钟后" and
"明天" but not "下午5点", "明天早上7点" or "星期五下午3点"; ovos-date-parser 0.29 has no
Chinese at all and hands it to dateparser (`benchmarks/time_parsing.py` has the figures).
Duckling (Facebook's rule-based parser, through the pyduckling-native-phihos binding)
parses both languages, and gives the span of the expression, so the rest of the sentence
("call mom") is what the reminder is about.

Duckling is initialised once per process (about 0.2 s) and each parse takes well under a
millisecond after the first.
"""

from __future__ import annotations

import threading
import unicodedata
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any
from zoneinfo import ZoneInfo

from babi.errors import BabiError

__all__ = ["Found", "TimeParser", "local_timezone"]

_LANGS = {"en": "EN", "zh": "ZH"}
_ZONEINFO = "/usr/share/zoneinfo"


def local_timezone() -> str:
    """The host's time zone name (``$TZ``, /etc/localtime), UTC when there is none."""
    try:
        import tzlocal

        return tzlocal.get_localzone_name() or "UTC"
    except Exception:
        return "UTC"


@dataclass(frozen=True, slots=True)
class Found:
    """One time expression: a moment (`at`) or a length (`duration`), and where it was."""

    start: int
    end: int
    at: datetime | None = None
    duration: timedelta | None = None
    grain: str = "second"
    """The finest unit given: "day" for "tomorrow" (a date, no time of day)."""
    later: tuple[datetime, ...] = ()
    """Duckling's next readings of the same words ("at 7" at 7:39: today 7:00, then
    tomorrow 7:00, ...), soonest first."""

    @property
    def has_time_of_day(self) -> bool:
        return self.at is not None and self.grain in ("hour", "minute", "second")


class _Duckling:
    """Duckling's process-wide state; parse calls are serialised (the binding is not
    documented as thread-safe)."""

    _lock = threading.Lock()
    _ready: Any = None

    @classmethod
    def get(cls) -> Any:
        with cls._lock:
            if cls._ready is None:
                try:
                    import duckling  # type: ignore[import-untyped]
                except ImportError as exc:  # pragma: no cover - a dependency
                    raise BabiError(f"time parsing needs pyduckling-native-phihos: {exc}") from exc
                duckling.init()
                cls._ready = (duckling, duckling.load_time_zones(_ZONEINFO))
            return cls._ready


class TimeParser:
    """`parse(text, language, now)`: every time and duration in `text`, first one first."""

    def __init__(self, timezone: str | None = None) -> None:
        self.timezone = timezone or local_timezone()
        self.tz = ZoneInfo(self.timezone)
        self._duckling, self._zones = _Duckling.get()
        self._dims = self._duckling.parse_dimensions(["time", "duration"])
        self._locales = {
            lang: self._duckling.default_locale_lang(self._duckling.parse_lang(code)) for lang, code in _LANGS.items()
        }

    def now(self) -> datetime:
        return datetime.now(self.tz)

    def parse(self, text: str, language: str, now: datetime | None = None) -> list[Found]:
        text = unicodedata.normalize("NFKC", text)
        now = now or self.now()
        locale = self._locales.get(language, self._locales["en"])
        ref = self._duckling.parse_ref_time(self._zones, self.timezone, int(now.timestamp()))
        context = self._duckling.Context(ref, locale)
        with _Duckling._lock:
            results = self._duckling.parse(text, context, self._dims, False)
        found = [f for f in (self._found(r) for r in results) if f is not None]
        return sorted(found, key=lambda f: f.start)

    def _found(self, result: dict[str, Any]) -> Found | None:
        value = result.get("value") or {}
        start, end = int(result["start"]), int(result["end"])
        if result.get("dim") == "duration":
            seconds = (value.get("normalized") or {}).get("value")
            return Found(start, end, duration=timedelta(seconds=float(seconds))) if seconds else None
        if value.get("type") == "interval":
            # Duckling reads "10分钟后" as the ten minutes after the next one (10:01-10:11
            # at 10:00): the moment meant is the end minus one step of its grain.
            both = value.get("from") and value.get("to")
            edge = (value.get("to") if both else (value.get("from") or value.get("to"))) or {}
            moment, grain = edge.get("value"), str(edge.get("grain", "minute"))
            if both and moment:
                moment = _minus_one(moment, grain)
        else:
            moment, grain = value.get("value"), value.get("grain", "second")
        if not moment:
            return None
        at = datetime.fromisoformat(moment).astimezone(self.tz)
        later = tuple(
            datetime.fromisoformat(v["value"]).astimezone(self.tz)
            for v in value.get("values", ())
            if isinstance(v, dict) and v.get("type") == "value" and v.get("value") and v.get("value") != moment
        )
        return Found(start, end, at=at, grain=str(grain), later=later)


_STEP = {"second": timedelta(seconds=1), "minute": timedelta(minutes=1), "hour": timedelta(hours=1)}


def _minus_one(iso: str, grain: str) -> str:
    return (datetime.fromisoformat(iso) - _STEP.get(grain, timedelta(0))).isoformat()
