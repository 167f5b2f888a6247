"""What Home Assistant is told: every discovery payload against its documented schema."""

from __future__ import annotations

import copy

import pytest

from babi.intents import DEFAULT_COMMANDS, Command, IntentMatcher
from babi.motions import MotionLibrary
from babi.mqtt.bridge import command_buttons
from babi.mqtt.discovery import DeviceInfo, Topics, discovery_messages

from .ha_schema import check


def device(node: str = "kitchen") -> DeviceInfo:
    return DeviceInfo(
        Topics("babi", node),
        "0.1.0",
        motions=sorted(MotionLibrary.builtin()),
        commands=command_buttons(IntentMatcher(DEFAULT_COMMANDS), "en"),
        emotions=["anger", "pleasure", "sadness", "surprise"],
    )


def test_every_discovery_payload_is_valid_for_home_assistant() -> None:
    messages = discovery_messages(device(), "homeassistant")
    problems = [p for topic, payload in messages for p in check(topic, payload)]
    assert problems == []
    components = {topic.split("/")[1] for topic, _ in messages}
    assert components == {"button", "text", "select", "sensor", "binary_sensor"}


def test_one_device_a_button_per_motion_and_command_and_the_entities_the_issue_names() -> None:
    info = device()
    messages = dict(discovery_messages(info, "homeassistant"))
    assert len({p["unique_id"] for p in messages.values()}) == len(messages)
    assert len({tuple(p["device"]["identifiers"]) for p in messages.values()}) == 1
    assert {p["availability_topic"] for p in messages.values()} == {"babi/kitchen/availability"}
    motion_buttons = {
        p["payload_press"]: p["command_topic"]
        for t, p in messages.items()
        if "/button/" in t and t.split("/")[3].startswith("motion_")
    }
    assert motion_buttons == dict.fromkeys(info.motions, "babi/kitchen/motion")
    say_buttons = {
        p["payload_press"] for t, p in messages.items() if "/button/" in t and p["command_topic"] == "babi/kitchen/say"
    }
    assert say_buttons == {"open", "close", "come on", "dance", "sing", "rotate"}
    stop = messages["homeassistant/button/babi_kitchen/stop/config"]
    assert stop["command_topic"] == "babi/kitchen/stop"
    text = messages["homeassistant/text/babi_kitchen/say/config"]
    assert text["command_topic"] == "babi/kitchen/say" and text["max"] == 255
    face = messages["homeassistant/select/babi_kitchen/face/config"]
    assert face["options"] == ["anger", "pleasure", "sadness", "surprise"]
    assert face["state_topic"] == "babi/kitchen/state/face"
    sensors = {t.split("/")[3]: p["state_topic"] for t, p in messages.items() if "sensor/" in t}
    assert sensors == {
        "link": "babi/kitchen/state/link",
        "motion": "babi/kitchen/state/motion",
        "speaking": "babi/kitchen/state/speaking",
        "heard": "babi/kitchen/state/heard",
        "reply": "babi/kitchen/state/reply",
    }


def test_two_nodes_share_no_topic_and_no_unique_id() -> None:
    a = discovery_messages(device("a"), "homeassistant")
    b = discovery_messages(device("b"), "homeassistant")
    assert not {t for t, _ in a} & {t for t, _ in b}
    assert not {p["unique_id"] for _, p in a} & {p["unique_id"] for _, p in b}
    topics = lambda ms: {p.get("command_topic") or p.get("state_topic") for _, p in ms}  # noqa: E731
    assert not topics(a) & topics(b)


def test_a_command_button_says_a_phrase_the_matcher_hears_as_that_command() -> None:
    # A later command that takes the phrase "open" wins it (plugins override built-ins
    # that way); the open button then says "open up", and a command left with no phrase
    # of its own gets no button at all.
    greet = Command("greet", {"en": ("open",)}, {"en": "Hi"}, None)
    shut = Command("shut", {"en": ("close",)}, {}, "close")
    matcher = IntentMatcher([*DEFAULT_COMMANDS, greet, shut, Command("close2", {"en": ("close",)}, {}, "close")])
    buttons = {b.name: b.phrase for b in command_buttons(matcher, "en")}
    assert buttons["open"] == "open up"
    assert buttons["greet"] == "open"
    assert "shut" not in buttons
    for name, phrase in buttons.items():
        assert matcher.match(phrase).command.name == name


@pytest.mark.parametrize(
    ("mutate", "problem"),
    [
        (lambda p: p.pop("command_topic"), "required key 'command_topic' missing"),
        (lambda p: p.update(comand_topic="x"), "unknown key 'comand_topic'"),
        (lambda p: p.update(retain="yes"), "'retain' must be a boolean"),
        (lambda p: p.update(command_topic="babi/+/say"), "not a valid topic"),
        (lambda p: p["device"].pop("identifiers"), "device needs identifiers"),
        (lambda p: p.update(icon="robot"), "is not prefix:name"),
    ],
)
def test_the_schema_check_catches_what_home_assistant_would_reject(mutate, problem) -> None:
    topic, payload = next(m for m in discovery_messages(device(), "homeassistant") if "/button/" in m[0])
    broken = copy.deepcopy(payload)
    mutate(broken)
    assert any(problem in p for p in check(topic, broken)), check(topic, broken)
    assert check(topic.replace("babi_kitchen", "babi kitchen"), payload)
