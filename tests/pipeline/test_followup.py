"""Follow-up turns, through a user's plugin in a plugin directory and the in-process daemon:
ask, answer, re-ask, "not mine", cancel, timeout, stop."""

from __future__ import annotations

import asyncio
import textwrap
from pathlib import Path

import pytest

from babi.config import parse_config
from babi.daemon import Daemon
from babi.pipeline.followup import FollowUp, FollowUps, is_cancel

PLUGIN = """
from babi.pipeline.followup import FollowUp


class Pizza:
    name = "pizza"

    async def handle(self, text, intent):
        if "pizza" not in text.lower():
            return None
        return FollowUp("Which size?", self.size, timeout_s=0.5, on_timeout=self.lapsed)

    async def size(self, text, intent):
        if text.lower() in ("small", "large"):
            return f"One {text.lower()} pizza."
        if text.lower() == "medium":
            return FollowUp("Medium is gone. Small or large?", self.size, timeout_s=5)
        return None

    async def lapsed(self):
        return "No pizza then."


def setup(ctx):
    ctx.add_skill(Pizza())
"""


@pytest.fixture
async def daemon(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("BABI_STATE_DIR", str(tmp_path / "state"))
    (tmp_path / "plugins").mkdir()
    (tmp_path / "plugins" / "pizza.py").write_text(PLUGIN)
    config = parse_config(
        textwrap.dedent(
            """
            [daemon]
            plugin_dirs = ["plugins"]
            [speech]
            engine = "null"
            realtime = false
            [audio]
            player = "null"
            """
        ),
        base_dir=tmp_path,
    )
    d = Daemon(config, socket=tmp_path / "babi.sock")
    await d.start()
    try:
        yield d
    finally:
        await d.close()


async def say(daemon: Daemon, text: str) -> dict:
    return await daemon._on_say({"text": text})


async def test_a_question_takes_the_next_utterance_and_may_ask_again(daemon: Daemon) -> None:
    asked = await say(daemon, "I want pizza")
    assert asked["reply"] == "Which size?" and asked["question"] is True
    again = await say(daemon, "medium")
    assert again["reply"] == "Medium is gone. Small or large?" and again["question"] is True
    done = await say(daemon, "large")
    assert done["reply"] == "One large pizza." and done["question"] is False
    assert (await say(daemon, "large"))["reply"] != "One large pizza."  # no question is open now


async def test_not_an_answer_is_handled_as_usual(daemon: Daemon) -> None:
    await say(daemon, "pizza please")
    opened = await say(daemon, "open")
    assert opened["command"] == "open" and opened["reply"] == "Hello, I am BaBi."
    assert daemon.followups.pending is None


async def test_cancel_in_either_language(daemon: Daemon) -> None:
    await say(daemon, "pizza")
    assert (await say(daemon, "cancel"))["reply"] == "Okay, cancelled."
    await say(daemon, "pizza")
    assert (await say(daemon, "取消"))["reply"] == "好的,已取消。"
    assert daemon.followups.pending is None


async def test_a_lapsed_question_says_its_timeout_text(daemon: Daemon) -> None:
    await say(daemon, "pizza")
    await asyncio.sleep(0.8)
    assert daemon.followups.pending is None and daemon.followups.lapsed == 1
    spoken = daemon.speech.speaker.spoken  # type: ignore[attr-defined]
    for _ in range(50):
        if "No pizza then." in spoken:
            break
        await asyncio.sleep(0.02)
    assert "No pizza then." in spoken
    assert (await say(daemon, "large"))["reply"] != "One large pizza."


async def test_stop_drops_the_question(daemon: Daemon) -> None:
    await say(daemon, "pizza")
    stopped = await say(daemon, "stop")
    assert stopped["command"] == "stop"
    assert daemon.followups.pending is None
    assert (await say(daemon, "small"))["reply"] != "One small pizza."


async def test_a_question_needs_a_timeout() -> None:
    async def answer(text, intent):
        return None

    with pytest.raises(ValueError, match="positive timeout"):
        FollowUps().ask(FollowUp("?", answer, timeout_s=0), "en")
    assert is_cancel("Never mind!", "en") and is_cancel("算了", "en") and not is_cancel("cancel the pizza", "en")
