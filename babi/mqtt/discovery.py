"""BaBi as Home Assistant sees it over MQTT: its topics and its discovery messages.

Pure data, no I/O. Each entity is announced with single-component discovery
(``<discovery_prefix>/<component>/babi_<node>/<object_id>/config``, retained), which every
Home Assistant release since 2021 reads; all entities share one ``device`` block, so they
appear as one device, and one availability topic that the broker's last will turns
"offline" when babi goes away without saying goodbye.

Commands go to ``<prefix>/<node>/say`` (text), ``/motion`` (a motion name), ``/stop`` and
``/face`` (an emotion); a command button is the command's own phrase sent to ``/say``, so
pressing it is exactly saying it. State is retained under ``<prefix>/<node>/state/...``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

LINK_STATES = ("connecting", "connected", "lost", "closed")
IDLE = "idle"
ON, OFF = "ON", "OFF"
MAX_STATE = 255
"""Home Assistant keeps at most 255 characters of a sensor's state (and of a text entity)."""

STATE_KEYS = ("link", "motion", "speaking", "heard", "reply", "face")


@dataclass(frozen=True, slots=True)
class Topics:
    """Every topic one node uses; several daemons on one broker differ by `node`."""

    prefix: str
    node: str

    @property
    def base(self) -> str:
        return f"{self.prefix}/{self.node}"

    @property
    def availability(self) -> str:
        return f"{self.base}/availability"

    @property
    def say(self) -> str:
        return f"{self.base}/say"

    @property
    def motion(self) -> str:
        return f"{self.base}/motion"

    @property
    def stop(self) -> str:
        return f"{self.base}/stop"

    @property
    def face(self) -> str:
        return f"{self.base}/face"

    @property
    def result(self) -> str:
        """Each command's outcome as JSON ({"ok": ..., "request": ...}), not retained."""
        return f"{self.base}/result"

    def state(self, key: str) -> str:
        return f"{self.base}/state/{key}"

    @property
    def commands(self) -> dict[str, str]:
        """Command topic -> the daemon request it becomes."""
        return {self.say: "say", self.motion: "motion", self.stop: "stop", self.face: "face"}


@dataclass(frozen=True, slots=True)
class CommandButton:
    """A command of the command list, pressed by saying `phrase`."""

    name: str
    phrase: str
    stop: bool = False


@dataclass(frozen=True, slots=True)
class DeviceInfo:
    topics: Topics
    version: str
    motions: Sequence[str] = ()
    commands: Sequence[CommandButton] = ()
    emotions: Sequence[str] = ()
    """The face's designed emotions; empty: no face select."""
    name: str = ""
    """Device name in Home Assistant; empty: "BaBi <node>"."""


@dataclass(frozen=True, slots=True)
class Entity:
    component: str
    object_id: str
    config: dict[str, Any] = field(default_factory=dict)


def object_id(text: str) -> str:
    """`text` as a discovery object id: Home Assistant accepts only [A-Za-z0-9_-]."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_") or "x"


def _label(name: str) -> str:
    return name.replace("_", " ").strip().capitalize()


def entities(info: DeviceInfo) -> list[Entity]:
    t = info.topics
    found: list[Entity] = []
    for command in info.commands:
        if command.stop:
            found.append(Entity("button", "stop", {"name": "Stop", "command_topic": t.stop, "icon": "mdi:stop"}))
            continue
        found.append(
            Entity(
                "button",
                f"command_{object_id(command.name)}",
                {"name": _label(command.name), "command_topic": t.say, "payload_press": command.phrase},
            )
        )
    for motion in info.motions:
        found.append(
            Entity(
                "button",
                f"motion_{object_id(motion)}",
                {
                    "name": f"Motion {_label(motion)}",
                    "command_topic": t.motion,
                    "payload_press": motion,
                    "icon": "mdi:robot",
                    "entity_category": "config",
                },
            )
        )
    found.append(
        Entity(
            "text",
            "say",
            {"name": "Say", "command_topic": t.say, "min": 1, "max": MAX_STATE, "icon": "mdi:message-text"},
        )
    )
    if info.emotions:
        found.append(
            Entity(
                "select",
                "face",
                {
                    "name": "Face",
                    "command_topic": t.face,
                    "state_topic": t.state("face"),
                    "options": list(info.emotions),
                    "icon": "mdi:emoticon",
                },
            )
        )
    found += [
        Entity(
            "sensor",
            "link",
            {
                "name": "Body link",
                "state_topic": t.state("link"),
                "device_class": "enum",
                "options": list(LINK_STATES),
                "icon": "mdi:bluetooth-connect",
            },
        ),
        Entity("sensor", "motion", {"name": "Motion", "state_topic": t.state("motion"), "icon": "mdi:robot-excited"}),
        Entity(
            "binary_sensor",
            "speaking",
            {
                "name": "Speaking",
                "state_topic": t.state("speaking"),
                "payload_on": ON,
                "payload_off": OFF,
                "icon": "mdi:account-voice",
            },
        ),
        Entity(
            "sensor", "heard", {"name": "Last utterance", "state_topic": t.state("heard"), "icon": "mdi:ear-hearing"}
        ),
        Entity("sensor", "reply", {"name": "Last reply", "state_topic": t.state("reply"), "icon": "mdi:message-reply"}),
    ]
    return found


def discovery_messages(info: DeviceInfo, discovery_prefix: str) -> list[tuple[str, dict[str, Any]]]:
    """(topic, payload) for every entity, to be published retained."""
    t = info.topics
    node_key = object_id(f"babi_{t.node}")
    device = {
        "identifiers": [node_key],
        "name": info.name or f"BaBi {t.node}",
        "manufacturer": "babi",
        "model": "BaBi phone robot",
        "sw_version": info.version,
    }
    origin = {"name": "babi", "sw_version": info.version}
    messages = []
    for entity in entities(info):
        payload = {
            **entity.config,
            "unique_id": f"{node_key}_{entity.object_id}",
            "availability_topic": t.availability,
            "payload_available": "online",
            "payload_not_available": "offline",
            "device": device,
            "origin": origin,
        }
        messages.append((f"{discovery_prefix}/{entity.component}/{node_key}/{entity.object_id}/config", payload))
    return messages
