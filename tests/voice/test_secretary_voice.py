"""Spoken, through `babi listen`: espeak-ng audio -> the daemon's VAD and the real vosk model ->
the thesis' English dialogue (6.2), a timer, and an e-mail confirmed by a spoken yes."""

from __future__ import annotations

import json
import socket
import wave
from pathlib import Path

from aiosmtpd.controller import Controller

from babi.chat.builtin import JOKES
from babi.voice.capture.source import SAMPLE_RATE
from tests.conftest import babi

from .support import clip, needs_espeak, needs_model

pytestmark = [needs_model, needs_espeak]

# The WAV holds no echo of BaBi's voice, so half duplex would only drop lines said while
# the (silent, timed) speaker "talks".
CONFIG = "[voice]\nhalf_duplex = false\n"


def spoken(path: Path, *lines: str, pause_s: float = 1.2) -> Path:
    pause = b"\x00\x00" * int(SAMPLE_RATE * pause_s)
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(SAMPLE_RATE)
        for n, line in enumerate(lines):
            w.writeframes(clip(line, seed=n).pcm + pause)
    return path


def listen(daemon, path: Path) -> list[dict]:
    result = babi("listen", str(path), "--json", "--socket", str(daemon.socket), timeout=180)
    assert result.returncode == 0, result.stderr
    return [{**json.loads(line)["extra"], "heard": json.loads(line)["text"]} for line in result.stdout.splitlines()]


def test_the_english_dialogue_spoken(daemon_factory, tmp_path: Path) -> None:
    daemon = daemon_factory(config=CONFIG)
    wav = spoken(
        tmp_path / "dialogue.wav",
        "open",
        "can i chat with you",
        "are you happy",
        # vosk-small hears espeak's "sing please" / "dance please" as "seeing please" /
        # "and sleaze" (the recognizer's accuracy is issue 10's); the thesis' own command
        # words (3.4.3: the user says "Sing", "Dance") are heard.
        "sing a song",
        "dance",
        "what is newton's first law",
        "tell me a joke",
    )
    heard = listen(daemon, wav)
    assert [(h["intent"], h["command"]) for h in heard] == [
        ("command", "open"),
        ("chat", None),
        ("chat", None),
        ("command", "sing"),
        ("command", "dance"),
        ("chat", None),
        ("chat", None),
    ], heard
    replies = [h["reply"] for h in heard]
    assert replies[:5] == ["Hello, I am BaBi.", "Of course you can!", "I am very happy to meet you.", "Okay!", "Okay!"]
    assert "Newton's first law" in replies[5]
    assert replies[6] in JOKES


def test_a_spoken_timer(daemon_factory, tmp_path: Path) -> None:
    daemon = daemon_factory(config=CONFIG)
    [heard] = listen(daemon, spoken(tmp_path / "timer.wav", "set a timer for three minutes"))
    assert heard["reply"] == "Timer set for 3 minutes.", heard
    items = json.loads(babi("reminders", "--json", env=daemon.env, check=True).stdout)["items"]
    assert [(i["kind"], i["text"]) for i in items] == [("timer", "3 minutes")]


class Mailbox:
    def __init__(self) -> None:
        self.messages: list[bytes] = []

    async def handle_DATA(self, server, session, envelope) -> str:
        self.messages.append(envelope.content)
        return "250 OK"


def test_a_spoken_email_with_a_spoken_yes(daemon_factory, tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    box = Mailbox()
    controller = Controller(box, hostname="127.0.0.1", port=port)
    controller.start()
    try:
        daemon = daemon_factory(
            config=CONFIG
            + f'[plugins.email]\nfrom = "babi@example.org"\nhost = "127.0.0.1"\nport = {port}\nsecurity = "none"\n'
            '[plugins.email.contacts]\nMom = { address = "mom@example.org", aliases = ["mother"] }\n'
        )
        # vosk-small hears espeak's "mom" as "some i'm"; "my mother" it hears.
        asked, answered = listen(
            daemon,
            spoken(tmp_path / "mail.wav", "send an email to my mother saying that i am late", "yes", pause_s=1.5),
        )
        # The recognizer sometimes adds a word ("i'm sorry i'm late"): the body is what it heard.
        body = asked["reply"].removeprefix("Send '").removesuffix("' to Mom?")
        assert asked["reply"] == f"Send '{body}' to Mom?" and body.endswith("late"), asked["heard"]
        assert answered["reply"] == f"Sent '{body}' to Mom.", answered["heard"]
        assert len(box.messages) == 1 and body.encode() in box.messages[0]
    finally:
        controller.stop()
