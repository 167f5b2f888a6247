"""The wire format of /events: every bus event has a stable name and a row in docs/web.md."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import babi.events as events
from babi.events import ChipNotification, CodeSent, Event, FaceChanged
from babi.protocol import MotorCode
from babi.web.messages import EVENT_TYPES, SERVER_TYPES, dumps, event_message, event_type

DOC = Path(__file__).resolve().parents[2] / "docs" / "web.md"


def bus_events() -> list[type[Event]]:
    return [
        cls
        for cls in vars(events).values()
        if isinstance(cls, type) and issubclass(cls, Event) and cls is not Event and dataclasses.is_dataclass(cls)
    ]


def test_every_bus_event_has_a_name_and_is_documented_with_its_fields() -> None:
    doc = DOC.read_text()
    classes = bus_events()
    assert len(classes) >= 12
    for cls in classes:
        assert cls.__name__ in EVENT_TYPES, f"give {cls.__name__} a message type in babi/web/messages.py"
        name = EVENT_TYPES[cls.__name__]
        row = next((line for line in doc.splitlines() if line.startswith(f"| `{name}` |")), None)
        assert row is not None, f"docs/web.md has no row for {name}"
        for field in dataclasses.fields(cls):
            if field.name != "t":
                assert f"`{field.name}`" in row, f"docs/web.md: {name} does not list {field.name}"
    for name in SERVER_TYPES:
        assert any(line.startswith(f"| `{name}` |") for line in doc.splitlines()), name


def test_an_event_becomes_plain_json() -> None:
    code = CodeSent(t=12.5, code=MotorCode.parse("01200+"), motion="rotation", run_id=3, scheduled=12.49)
    message = json.loads(dumps(event_message(code, wall=1_700_000_000.25)))
    assert message == {
        "type": "code_sent",
        "t": 12.5,
        "wall": 1_700_000_000.25,
        "code": "01200+",
        "motion": "rotation",
        "run_id": 3,
        "scheduled": 12.49,
        "keepalive": False,
    }
    chip = json.loads(dumps(event_message(ChipNotification(t=1.0, transport="ble", data=b"OK\n"), wall=2.0)))
    assert chip["data"] == "4f4b0a"
    face = event_message(FaceChanged(t=1.0, emotion="anger", speaking=True), wall=2.0, genes=[1, 2])
    assert face["type"] == "face" and face["genes"] == [1, 2]
    odd = event_message(
        CodeSent(t=1.0, code=MotorCode.parse("00000+"), motion=None, run_id=None, scheduled=math.nan), wall=2.0
    )
    assert odd["scheduled"] is None  # never NaN on the wire


def test_a_plugins_event_gets_its_class_name_in_snake_case() -> None:
    @dataclasses.dataclass(frozen=True, slots=True)
    class ReminderDue(Event):
        what: str

    assert event_type(ReminderDue(t=0.0, what="tea")) == "reminder_due"
