"""Home Assistant's documented MQTT discovery schema, for the platforms babi announces.

Written from the configuration-variable tables of Home Assistant's MQTT docs
(https://www.home-assistant.io/integrations/button.mqtt/, text.mqtt, select.mqtt,
sensor.mqtt, binary_sensor.mqtt; discovery rules in /integrations/mqtt/#mqtt-discovery):
per platform, the keys that are required, every key that is allowed and its type. Home
Assistant drops a discovery payload with a missing required key or a wrongly typed value
(and logs an error); an unknown key is a typo it silently ignores, so it fails here.
`check` returns every problem found, so a failing test names them all.
"""

from __future__ import annotations

import re
from typing import Any

STR, INT, BOOL, LIST, MAP = "string", "integer", "boolean", "list", "map"

TOPIC = re.compile(r"^[^#+\x00]+$")
ID = re.compile(r"^[A-Za-z0-9_-]+$")
"""node_id and object_id in a discovery topic."""
ICON = re.compile(r"^[a-z0-9-]+:[a-z0-9-]+$")

COMMON: dict[str, str] = {
    "availability": LIST,
    "availability_mode": STR,
    "availability_template": STR,
    "availability_topic": STR,
    "device": MAP,
    "enabled_by_default": BOOL,
    "encoding": STR,
    "entity_category": STR,
    "entity_picture": STR,
    "icon": STR,
    "json_attributes_template": STR,
    "json_attributes_topic": STR,
    "name": STR,
    "object_id": STR,
    "default_entity_id": STR,
    "origin": MAP,
    "payload_available": STR,
    "payload_not_available": STR,
    "qos": INT,
    "unique_id": STR,
}

PLATFORMS: dict[str, tuple[set[str], dict[str, str]]] = {
    "button": (
        {"command_topic"},
        {"command_template": STR, "command_topic": STR, "device_class": STR, "payload_press": STR, "retain": BOOL},
    ),
    "text": (
        {"command_topic"},
        {
            "command_template": STR,
            "command_topic": STR,
            "max": INT,
            "min": INT,
            "mode": STR,
            "pattern": STR,
            "retain": BOOL,
            "state_topic": STR,
            "value_template": STR,
        },
    ),
    "select": (
        {"command_topic", "options"},
        {
            "command_template": STR,
            "command_topic": STR,
            "optimistic": BOOL,
            "options": LIST,
            "retain": BOOL,
            "state_topic": STR,
            "value_template": STR,
        },
    ),
    "sensor": (
        {"state_topic"},
        {
            "device_class": STR,
            "expire_after": INT,
            "force_update": BOOL,
            "last_reset_value_template": STR,
            "options": LIST,
            "state_class": STR,
            "state_topic": STR,
            "suggested_display_precision": INT,
            "unit_of_measurement": STR,
            "value_template": STR,
        },
    ),
    "binary_sensor": (
        {"state_topic"},
        {
            "device_class": STR,
            "expire_after": INT,
            "force_update": BOOL,
            "off_delay": INT,
            "payload_off": STR,
            "payload_on": STR,
            "state_topic": STR,
            "value_template": STR,
        },
    ),
}

DEVICE_KEYS = {
    "configuration_url": STR,
    "connections": LIST,
    "hw_version": STR,
    "identifiers": LIST,
    "manufacturer": STR,
    "model": STR,
    "model_id": STR,
    "name": STR,
    "serial_number": STR,
    "suggested_area": STR,
    "sw_version": STR,
    "via_device": STR,
}
ORIGIN_KEYS = {"name": STR, "sw_version": STR, "support_url": STR}
ENTITY_CATEGORIES = {"config", "diagnostic"}
AVAILABILITY_MODES = {"all", "any", "latest"}
BUTTON_CLASSES = {"identify", "restart", "update"}
BINARY_SENSOR_CLASSES = {
    "battery", "battery_charging", "carbon_monoxide", "cold", "connectivity", "door", "garage_door", "gas",
    "heat", "light", "lock", "moisture", "motion", "moving", "occupancy", "opening", "plug", "power",
    "presence", "problem", "running", "safety", "smoke", "sound", "tamper", "update", "vibration", "window",
}  # fmt: skip


def _typed(value: Any, kind: str) -> bool:
    return {
        STR: lambda v: isinstance(v, str),
        INT: lambda v: isinstance(v, int) and not isinstance(v, bool),
        BOOL: lambda v: isinstance(v, bool),
        LIST: lambda v: isinstance(v, list),
        MAP: lambda v: isinstance(v, dict),
    }[kind](value)


def check(topic: str, payload: Any, discovery_prefix: str = "homeassistant") -> list[str]:
    """Problems Home Assistant would have with this discovery message; [] when none."""
    problems: list[str] = []
    parts = topic.split("/")
    if len(parts) not in (4, 5) or parts[0] != discovery_prefix or parts[-1] != "config":
        return [f"{topic}: not <prefix>/<component>/[<node_id>/]<object_id>/config"]
    component = parts[1]
    if component not in PLATFORMS:
        return [f"{topic}: component {component!r} is not one checked here"]
    for part in parts[2:-1]:
        if not ID.match(part):
            problems.append(f"{topic}: {part!r} is not a valid node_id/object_id ([A-Za-z0-9_-]+)")
    if not isinstance(payload, dict):
        return [*problems, f"{topic}: the payload must be a JSON object"]
    required, specific = PLATFORMS[component]
    allowed = {**COMMON, **specific}
    where = f"{component} {topic}"
    for key in sorted(required - payload.keys()):
        problems.append(f"{where}: required key {key!r} missing")
    for key, value in payload.items():
        kind = allowed.get(key)
        if kind is None:
            problems.append(f"{where}: unknown key {key!r}")
        elif not (value is None and key in {"name", "device_class"}) and not _typed(value, kind):
            problems.append(f"{where}: {key!r} must be a {kind}, got {value!r}")
    for key in ("command_topic", "state_topic", "availability_topic", "json_attributes_topic"):
        value = payload.get(key)
        if isinstance(value, str) and (not TOPIC.match(value) or "//" in value or value.startswith("/")):
            problems.append(f"{where}: {key} {value!r} is not a valid topic to publish/subscribe")
    if "availability" in payload and "availability_topic" in payload:
        problems.append(f"{where}: availability and availability_topic must not be used together")
    if payload.get("availability_mode") not in (None, *AVAILABILITY_MODES):
        problems.append(f"{where}: availability_mode must be all, any or latest")
    if payload.get("entity_category") not in (None, *ENTITY_CATEGORIES):
        problems.append(f"{where}: entity_category must be config or diagnostic")
    if isinstance(payload.get("icon"), str) and not ICON.match(payload["icon"]):
        problems.append(f"{where}: icon {payload['icon']!r} is not prefix:name")
    if payload.get("qos") not in (None, 0, 1, 2):
        problems.append(f"{where}: qos must be 0, 1 or 2")
    device = payload.get("device")
    if isinstance(device, dict):
        if "unique_id" not in payload:
            problems.append(f"{where}: device only works with unique_id")
        if not device.get("identifiers") and not device.get("connections"):
            problems.append(f"{where}: device needs identifiers or connections")
        for key, value in device.items():
            if key not in DEVICE_KEYS:
                problems.append(f"{where}: unknown device key {key!r}")
            elif not (key == "identifiers" and isinstance(value, str)) and not _typed(value, DEVICE_KEYS[key]):
                problems.append(f"{where}: device.{key} must be a {DEVICE_KEYS[key]}")
    origin = payload.get("origin")
    if isinstance(origin, dict):
        if not isinstance(origin.get("name"), str):
            problems.append(f"{where}: origin needs a name")
        problems += [f"{where}: unknown origin key {k!r}" for k in origin if k not in ORIGIN_KEYS]
    if component == "button" and payload.get("device_class") not in (None, *BUTTON_CLASSES):
        problems.append(f"{where}: button device_class must be identify, restart or update")
    if component == "text":
        low, high = payload.get("min", 0), payload.get("max", 255)
        if not (isinstance(low, int) and isinstance(high, int) and 0 <= low <= high <= 255):
            problems.append(f"{where}: text needs 0 <= min <= max <= 255")
        if payload.get("mode", "text") not in ("text", "password"):
            problems.append(f"{where}: text mode must be text or password")
    if component == "select":
        options = payload.get("options")
        if isinstance(options, list) and not all(isinstance(o, str) for o in options):
            problems.append(f"{where}: select options must be strings")
    if component == "sensor" and "options" in payload:
        if payload.get("device_class") != "enum":
            problems.append(f"{where}: sensor options need device_class enum")
        if "state_class" in payload or "unit_of_measurement" in payload:
            problems.append(f"{where}: sensor options exclude state_class and unit_of_measurement")
        if not payload["options"]:
            problems.append(f"{where}: sensor options must not be empty")
    if component == "binary_sensor" and payload.get("device_class") not in (None, *BINARY_SENSOR_CLASSES):
        problems.append(f"{where}: unknown binary_sensor device_class {payload['device_class']!r}")
    return problems
