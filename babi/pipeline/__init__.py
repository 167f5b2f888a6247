"""The dialogue pipeline: one utterance from its text to BaBi's answer (thesis 4.2).

Read the modules in the order an utterance passes them:

- `intent`: the entry. `IntentStage.submit` takes text from any input (socket, voice,
  web), matches it (`babi.intents`) and, for "stop", stops motion and speech at once.
  A command plays its motion on the body (`babi.body`) and gets its prepared reply;
  chat goes on to
- `chat`: skills (plugins) and then the chat backend (`babi.chat`) answer; the answer's
  emotion comes from the face.
- `utterance`: the `Utterance` and its `Reply`, and the `Replier` where every utterance
  ends: the reply goes to speech, onto the bus and back to whoever asked.
- `speech`: replies are spoken in order; `interrupt` cuts them.
- `face`: the face follows replies and speech on the bus (`babi.events`).

Stages are joined by bounded queues, so a flood of requests is refused as busy at the
entry instead of growing without end.
"""

from babi.pipeline.chat import ChatStage, Emotions, Skill
from babi.pipeline.face import FaceStage
from babi.pipeline.intent import IntentStage, MotionPlayer
from babi.pipeline.speech import SpeechStage
from babi.pipeline.utterance import BODY_NOT_CONNECTED, BUSY, Replier, Reply, Utterance

__all__ = [
    "BODY_NOT_CONNECTED",
    "BUSY",
    "ChatStage",
    "Emotions",
    "FaceStage",
    "IntentStage",
    "MotionPlayer",
    "Replier",
    "Reply",
    "Skill",
    "SpeechStage",
    "Utterance",
]
