"""The thesis' dialogue (6.2) with the default configuration, in Chinese and in English,
through `babi say` to the daemon: replies and voices follow the utterance's language."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest

from babi.chat.builtin import JOKES, JOKES_ZH

WAVFILE = '[speech]\nengine = "wavfile"\nrealtime = false\nwav_dir = "{wav}"\n'

# (utterance, intent, command, motion, reply or None for "any non-empty answer")
DIALOGUE_ZH = [
    ("打开。", "command", "open", "open", "你好,我叫波比。"),
    ("我能和你聊天吗!", "chat", None, None, "当然可以!"),
    ("你高兴吗?", "chat", None, None, "很高兴见到你。"),
    ("唱个歌吧!", "command", "sing", "sing", "好的!"),
    ("跳个舞吧!", "command", "dance", "dance", "好的!"),
    ("红烧肉怎么做?", "chat", None, None, None),
    ("牛顿第一定律是什么?", "chat", None, None, None),
    ("说个笑话。", "chat", None, None, None),
]
DIALOGUE_EN = [
    ("open", "command", "open", "open", "Hello, I am BaBi."),
    ("Can I chat with you?", "chat", None, None, "Of course you can!"),
    ("Are you happy?", "chat", None, None, "I am very happy to meet you."),
    ("Sing please!", "command", "sing", "sing", "Okay!"),
    ("Dance please!", "command", "dance", "dance", "Okay!"),
    ("How do I cook braised pork?", "chat", None, None, None),
    ("What is Newton's first law?", "chat", None, None, None),
    ("Tell me a joke", "chat", None, None, None),
]


def _hold(daemon, dialogue, language: str) -> list[dict]:
    replies = []
    for text, intent, command, motion, expected in dialogue:
        result = daemon.say(text, "--json")
        assert result.returncode == 0, result.stderr
        reply = json.loads(result.stdout)
        assert (reply["intent"], reply["command"], reply["motion"], reply["language"]) == (
            intent,
            command,
            motion,
            language,
        ), (text, reply)
        assert reply["reply"], (text, reply)
        if expected is not None:
            assert reply["reply"] == expected, (text, reply)
        replies.append(reply)
    return replies


@pytest.mark.parametrize(("dialogue", "language"), [(DIALOGUE_ZH, "zh"), (DIALOGUE_EN, "en")])
def test_the_thesis_dialogue_holds_on_the_default_config(
    tmp_path: Path, daemon_factory, dialogue: list, language: str
) -> None:
    wav = tmp_path / "wav"
    daemon = daemon_factory(config=WAVFILE.format(wav=wav))
    replies = _hold(daemon, dialogue, language)
    chinese = re.compile("[\u4e00-\u9fff]")
    for reply in replies:
        assert bool(chinese.search(reply["reply"])) == (language == "zh"), reply
    newton, joke = replies[6]["reply"], replies[7]["reply"]
    assert ("牛顿第一定律" in newton) if language == "zh" else ("Newton's first law" in newton)
    assert joke in (JOKES_ZH if language == "zh" else JOKES)
    # Spoken in the utterance's language: espeak-ng's Mandarin voice for Chinese.
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and daemon.log().count(" -> ") < len(dialogue):
        time.sleep(0.1)
    voices = re.findall(r"said .* \(\d+\.\d+ s, voice (\S+)\)", daemon.log())
    assert len(voices) >= len(dialogue)
    assert set(voices) == ({"cmn"} if language == "zh" else {"en"})
    assert len(list(wav.glob("*.wav"))) >= len(dialogue)


def test_both_languages_in_one_session_and_the_body_opens(daemon_factory) -> None:
    daemon = daemon_factory()
    opened = json.loads(daemon.say("打开。", "--json").stdout)
    assert opened["reply"] == "你好,我叫波比。" and opened["motion"] == "open"
    assert json.loads(daemon.say("Can I chat with you?", "--json").stdout)["reply"] == "Of course you can!"
    assert json.loads(daemon.say("不要跳舞", "--json").stdout)["intent"] == "chat"
    deadline = time.monotonic() + 10
    height = 0.0
    while time.monotonic() < deadline:
        status = json.loads(_status(daemon))
        height = status["body"]["emulator"]["height_mm"]
        if height > 165 and status["body"]["motion"] is None:
            break
        time.sleep(0.2)
    assert height == pytest.approx(170, abs=3)
    assert json.loads(_status(daemon))["languages"] == ["en", "zh"]


def _status(daemon) -> str:
    from tests.conftest import babi

    return babi("status", "--json", "--socket", str(daemon.socket), env=daemon.env, check=True).stdout
