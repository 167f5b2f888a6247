"""The JSON messages of the ``/events`` websocket (docs/web.md has the table).

Every bus event becomes one object: ``type`` (a stable short name, below), ``t`` (the
daemon's loop clock, seconds, for intervals between events), ``wall`` (Unix time when it
was published, for latency measured elsewhere on the same host) and the event's own
fields. Names are looked up by class name so that moving an event class between modules
does not change the wire format.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import re
from collections.abc import Mapping
from typing import Any

from babi.events import Event

EVENT_TYPES: Mapping[str, str] = {
    "UtteranceHeard": "heard",
    "IntentMatched": "intent",
    "ReplyReady": "reply",
    "SpeakingStarted": "speaking_started",
    "SpeakingFinished": "speaking_finished",
    "FaceChanged": "face",
    "MotionStarted": "motion_started",
    "CodeSent": "code_sent",
    "MotionFinished": "motion_finished",
    "MotionAborted": "motion_aborted",
    "LinkStateChanged": "link",
    "ChipNotification": "chip_notification",
    "WakeWordDetected": "wake",
}
"""Bus event class -> message type. An event a plugin defines gets its class name in snake case."""

SERVER_TYPES = ("hello", "body", "utterance", "response", "error")
"""Messages the server adds to the bus events: the first message, body-state frames, the
conversation log, answers to requests sent on the socket, and refusals of bad input."""


def event_type(event: Event) -> str:
    name = type(event).__name__
    return EVENT_TYPES.get(name) or re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def event_message(event: Event, *, wall: float, **extra: Any) -> dict[str, Any]:
    message: dict[str, Any] = {"type": event_type(event), "t": round(event.t, 6), "wall": round(wall, 6)}
    for field in dataclasses.fields(event):
        if field.name != "t":
            message[field.name] = jsonable(getattr(event, field.name))
    message.update(extra)
    return message


def jsonable(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, (bytes, bytearray)):
        return bytes(value).hex()
    if isinstance(value, enum.Enum):
        return jsonable(value.value)
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [jsonable(v) for v in value]
    return str(value)


def dumps(message: Mapping[str, Any]) -> str:
    return json.dumps(message, ensure_ascii=False, separators=(",", ":"), allow_nan=False)
