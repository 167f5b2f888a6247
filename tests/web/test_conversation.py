"""The last utterances, rebuilt from the bus: a reply goes to the utterance it answers."""

from __future__ import annotations

from babi.events import IntentMatched, ReplyReady, UtteranceHeard
from babi.web.conversation import Conversation


def test_a_command_answered_before_an_earlier_chat_goes_to_the_right_row() -> None:
    log = Conversation()
    log.update(UtteranceHeard(t=0.0, text="What is Newton's first law?", source="web"), 1.0)
    log.update(IntentMatched(t=0.1, text="what is newton s first law", kind="chat", command=None), 1.1)
    log.update(UtteranceHeard(t=0.2, text="open", source="socket"), 1.2)
    log.update(IntentMatched(t=0.3, text="open", kind="command", command="open"), 1.3)
    log.update(ReplyReady(t=0.3, text="Hello, I am BaBi.", intent="command", command="open", motion="open"), 1.3)
    entry = log.update(
        ReplyReady(t=2.0, text="A body keeps moving...", intent="chat", command=None, motion=None, emotion="surprise"),
        3.0,
    )
    assert entry is not None and entry.text == "What is Newton's first law?"
    chat, command = log.as_list()
    assert chat["reply"] == "A body keeps moving..." and chat["emotion"] == "surprise" and chat["kind"] == "chat"
    assert command["reply"] == "Hello, I am BaBi." and command["command"] == "open" and command["motion"] == "open"


def test_it_keeps_the_last_fifty_and_ignores_replies_it_cannot_place() -> None:
    log = Conversation()
    assert log.update(ReplyReady(t=0.0, text="?", intent="chat", command=None, motion=None), 0.0) is None
    for i in range(60):
        log.update(UtteranceHeard(t=float(i), text=f"u{i}", source="web"), float(i))
    entries = log.as_list()
    assert len(entries) == 50 and entries[0]["text"] == "u10" and entries[-1]["text"] == "u59"
