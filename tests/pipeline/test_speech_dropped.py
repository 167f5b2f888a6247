"""An answer the full speech queue could not take is flagged, not silently unsaid."""

from __future__ import annotations

import asyncio

from babi.events import EventBus
from babi.pipeline import Replier, SpeechStage
from babi.pipeline.utterance import Utterance
from babi.speech.speaker import NullSpeaker


async def test_a_reply_the_full_speech_queue_drops_says_so() -> None:
    bus = EventBus()
    speech = SpeechStage(NullSpeaker(realtime=False), bus, maxsize=1)  # not running: the queue stays full
    replier = Replier(speech, bus)
    loop = asyncio.get_running_loop()

    def utterance(text: str) -> Utterance:
        return Utterance(text=text, source="test", t_received=loop.time(), reply=loop.create_future())

    first = replier.finish(utterance("a"), "First answer.")
    second = replier.finish(utterance("b"), "Second answer.")
    silent = replier.finish(utterance("c"), "")
    assert first.spoken and not first.speech_dropped
    assert not second.spoken and second.speech_dropped and second.as_dict()["speech_dropped"] is True
    assert not silent.speech_dropped  # nothing to say is not a dropped answer
