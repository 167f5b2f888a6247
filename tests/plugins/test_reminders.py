"""The reminders skill through the daemon: `babi say` in both languages, due items spoken
with the face and the attention motion, missed items at the next start, kill -9, the CLI."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from babi.secretary.store import Agenda, agenda_path
from tests.conftest import babi

WAIT = 15.0


def say(daemon, text: str) -> dict:
    result = daemon.say(text, "--json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def agenda_items(daemon, *extra: str) -> list[dict]:
    result = babi("reminders", "list", "--json", *extra, env=daemon.env, check=True)
    return json.loads(result.stdout)["items"]


def wait_for(predicate, timeout: float = WAIT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return False


def test_set_list_schedule_and_cancel_in_english(daemon_factory) -> None:
    daemon = daemon_factory()
    assert say(daemon, "remind me to call mom tomorrow at 5 pm")["reply"] == (
        "Okay, I will remind you to call mom tomorrow at 5:00 PM."
    )
    assert say(daemon, "set a timer for 3 minutes")["reply"] == "Timer set for 3 minutes."
    assert say(daemon, "wake me up tomorrow at 7")["reply"] == "Alarm set for tomorrow at 7:00 AM."
    assert say(daemon, "add dentist tomorrow at 3")["reply"] == "Added dentist tomorrow at 3:00 PM."
    kinds = sorted(i["kind"] for i in agenda_items(daemon))
    assert kinds == ["alarm", "event", "reminder", "timer"]
    listed = say(daemon, "what are my reminders")["reply"]
    assert listed == "You have 1 reminder: call mom tomorrow at 5:00 PM."
    schedule = say(daemon, "what's on my schedule tomorrow")["reply"]
    assert schedule == "Tomorrow you have: alarm 7:00 AM; dentist 3:00 PM; call mom 5:00 PM."
    assert say(daemon, "cancel the timer")["reply"] == "Cancelled the timer 3 minutes."
    assert say(daemon, "what timers do I have")["reply"] == "You have no timers."
    status = babi("status", "--socket", str(daemon.socket), env=daemon.env, check=True).stdout
    assert "next:   alarm" in status


def test_set_list_schedule_and_cancel_in_chinese(daemon_factory) -> None:
    daemon = daemon_factory()
    assert say(daemon, "提醒我明天下午5点给妈妈打电话")["reply"] == "好的,我会在明天下午5:00提醒你给妈妈打电话。"
    assert say(daemon, "设一个3分钟的计时器")["reply"] == "好的,计时3分钟。"
    assert say(daemon, "明天早上7点叫醒我")["reply"] == "闹钟定在明天早上7:00。"
    assert say(daemon, "添加日程明天下午3点看牙医")["reply"] == "已添加:明天下午3:00看牙医。"
    assert say(daemon, "明天有什么安排")["reply"] == "明天的安排:早上7:00 闹钟;下午3:00 看牙医;下午5:00 给妈妈打电话。"
    assert say(daemon, "我有哪些提醒")["reply"] == "你有1个提醒:明天下午5:00 给妈妈打电话。"
    assert say(daemon, "取消计时器")["reply"] == "已取消计时器:3分钟。"
    items = agenda_items(daemon)
    assert {i["language"] for i in items} == {"zh"} and len(items) == 3


def test_a_command_word_inside_a_reminder_is_not_an_order(daemon_factory) -> None:
    daemon = daemon_factory()
    reply = say(daemon, "remind me to close the window in 10 minutes")
    assert reply["intent"] == "chat" and reply["motion"] is None
    assert reply["reply"].startswith("Okay, I will remind you to close the window today at ")


def test_unreadable_and_past_times(daemon_factory) -> None:
    daemon = daemon_factory()
    asked = say(daemon, "remind me to feed the cat at blorp")
    assert asked["question"] and asked["reply"] == "When should I remind you to feed the cat at blorp?"
    assert (
        say(daemon, "tomorrow at 8 pm")["reply"]
        == "Okay, I will remind you to feed the cat at blorp tomorrow at 8:00 PM."
    )
    day_only = say(daemon, "remind me to water the plants tomorrow")
    assert day_only["question"] and day_only["reply"] == "At what time tomorrow?"
    assert say(daemon, "at 9 am")["reply"] == "Okay, I will remind you to water the plants tomorrow at 9:00 AM."
    assert say(daemon, "remind me to feed the cat yesterday at 5 pm")["reply"] == "That time has passed."
    assert say(daemon, "提醒我昨天下午5点喂猫")["reply"] == "那个时间已经过去了。"
    asked = say(daemon, "set a timer")
    assert asked["reply"] == "For how long?"
    assert (
        say(daemon, "blorp")["reply"]
        == "Sorry, I still could not tell the time. Please try again, for example: at 5 pm."
    )
    assert len(agenda_items(daemon)) == 2


def test_due_items_speak_show_the_face_and_nod_only_when_open(emulator, daemon_factory, tmp_path: Path) -> None:
    daemon = daemon_factory("--port", emulator.pty)
    assert say(daemon, "remind me to drink water in 2 seconds")["reply"].startswith("Okay, I will remind you")
    assert wait_for(lambda: "announced 'Reminder: drink water.' (motion None)" in daemon.log()), daemon.log()[-2000:]
    status = json.loads(babi("status", "--json", "--socket", str(daemon.socket), env=daemon.env, check=True).stdout)
    assert status["face"]["emotion"] == "surprise"
    assert not [f for f in emulator.frames() if f["code"][0] == "2"]  # closed: the camera stayed in
    assert say(daemon, "open")["motion"] == "open"
    assert wait_for(lambda: emulator.frames() and emulator.frames()[-1]["state"]["height_mm"] > 165)
    time.sleep(1.5)  # the open motion ends with a hold
    assert say(daemon, "提醒我3秒后喝水")["language"] == "zh"
    assert wait_for(lambda: "announced '提醒:喝水。' (motion attention)" in daemon.log()), daemon.log()[-2000:]
    assert wait_for(lambda: any(f["code"][0] == "2" for f in emulator.frames()))  # the camera lifted
    assert emulator.frames()[-1]["code"] == "00000+" or wait_for(lambda: emulator.frames()[-1]["code"] == "00000+")
    done = agenda_items(daemon, "--all")
    assert [i["state"] for i in done] == ["done", "done"]


def test_a_reminder_due_while_down_is_announced_at_the_next_start(daemon_factory, tmp_path: Path) -> None:
    daemon = daemon_factory()
    assert say(daemon, "remind me to stretch in 2 seconds")["reply"].startswith("Okay")
    daemon.stop()
    time.sleep(2.5)
    again = daemon_factory()
    assert wait_for(lambda: "While I was off, this was due today at" in again.log()), again.log()[-2000:]
    assert "stretch" in again.log()
    [item] = agenda_items(again, "--all")
    assert item["state"] == "done" and item["late"] is True


def test_kill_9_keeps_every_acknowledged_item_and_the_cli_cancels(daemon_factory, tmp_path: Path) -> None:
    daemon = daemon_factory()
    for n in range(5):
        assert say(daemon, f"remind me to do task {'abcde'[n]} tomorrow at {n + 1} pm")["reply"].startswith("Okay")
    os.kill(daemon.proc.pid, signal.SIGKILL)
    daemon.proc.wait(10)
    (tmp_path / "babi.sock").unlink(missing_ok=True)
    with Agenda(agenda_path(tmp_path / "state")) as agenda:
        assert agenda.integrity() == "ok"
        assert sorted(i.text for i in agenda.pending()) == [f"do task {c}" for c in "abcde"]
    again = daemon_factory()
    soon = say(again, "remind me to look up in 3 seconds")
    assert soon["reply"].startswith("Okay")
    [pending] = [i for i in agenda_items(again) if i["text"] == "look up"]
    cancelled = json.loads(babi("reminders", "cancel", str(pending["id"]), "--json", env=again.env, check=True).stdout)
    assert cancelled["cancelled"]["id"] == pending["id"]
    time.sleep(4.5)
    assert "Reminder: look up" not in again.log()  # cancelled outside the daemon: it never fires
    refused = babi("reminders", "cancel", str(pending["id"]), env=again.env)
    assert refused.returncode == 1 and "already cancelled" in refused.stderr


@pytest.mark.parametrize("bad", ['open_body = "yes"', "poll_s = 0", "colour = 1"])
def test_bad_settings_disable_the_plugin_with_a_clear_error(daemon_factory, bad: str) -> None:
    daemon = daemon_factory(config=f"[plugins.reminders]\n{bad}\n")
    status = json.loads(babi("status", "--json", "--socket", str(daemon.socket), env=daemon.env, check=True).stdout)
    [plugin] = [p for p in status["plugins"] if p["name"] == "reminders"]
    assert plugin["loaded"] is False and "plugins.reminders" in plugin["error"]
    assert say(daemon, "open")["command"] == "open"  # the daemon runs on
