"""A whole pipeline of real parts on the event loop: the emulated body, a silent speaker that
takes as long as speaking would, the built-in chat (or a real HTTP chat server on 127.0.0.1)."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import pytest

from babi.body import Body
from babi.chat.backend import ChatBackend
from babi.chat.builtin import BuiltinResponder
from babi.events import CodeSent, Event, EventBus
from babi.intents import DEFAULT_COMMANDS, Command, IntentMatcher, merge_commands
from babi.motions import MotionLibrary
from babi.pipeline import ChatStage, Emotions, IntentStage, Replier, SpeechStage
from babi.scheduler import Policy, SchedulerConfig
from babi.speech.speaker import NullSpeaker
from babi.tasks import TaskSupervisor
from babi.transport.emulator import EmulatorTransport
from firmware_emulator.emulator import Emulator
from tests.chat.conftest import chat_server  # noqa: F401  (a fixture, shared)


@dataclass
class Bench:
    bus: EventBus
    body: Body
    transport: EmulatorTransport
    speaker: NullSpeaker
    speech: SpeechStage
    replier: Replier
    chat: ChatStage
    intents: IntentStage
    tasks: TaskSupervisor
    events: list[Event] = field(default_factory=list)

    def codes(self) -> list[tuple[float, str]]:
        return [(e.t, str(e.code)) for e in self.events if isinstance(e, CodeSent)]

    async def say(self, text: str, *, source: str = "test") -> Any:
        return await self.intents.submit(text, source=source).reply


MakeBench = Callable[..., Awaitable[Bench]]


@pytest.fixture
async def bench() -> AsyncIterator[MakeBench]:
    made: list[Bench] = []

    async def make(
        *,
        backend: ChatBackend | None = None,
        commands: Sequence[Command] = (),
        skills: Sequence[Any] = (),
        emotions: Emotions | None = None,
        policy: str = "preempt",
    ) -> Bench:
        bus = EventBus()
        tasks = TaskSupervisor()
        transport = EmulatorTransport(Emulator(watchdog_s=2.0))
        motions = MotionLibrary.builtin()
        body = Body(
            transport,
            motions,
            bus,
            scheduler_config=SchedulerConfig(policy=Policy(policy)),
            spawn=tasks.spawn_owned,
        )
        await body.start()
        assert await body.link.wait_connected(5)
        speaker = NullSpeaker(realtime=True)
        speech = SpeechStage(speaker, bus)
        replier = Replier(speech, bus)
        chat = ChatStage(backend or BuiltinResponder(), replier, body, skills=skills, emotions=emotions)
        matcher = IntentMatcher(merge_commands(DEFAULT_COMMANDS, commands))
        intents = IntentStage(matcher, motions, body, speech, chat, replier, bus)
        b = Bench(bus, body, transport, speaker, speech, replier, chat, intents, tasks)
        bus.add_listener(b.events.append)
        for stage, name in ((speech.run(), "speech"), (chat.run(), "chat"), (intents.run(), "intents")):
            tasks.spawn(stage, name)
        made.append(b)
        return b

    yield make
    for b in made:
        await b.tasks.close()
        await b.speech.interrupt()
        await b.body.close()
        assert not b.tasks.failures, b.tasks.failures


async def wait_for(predicate: Callable[[], bool], timeout: float = 5.0) -> None:
    async with asyncio.timeout(timeout):
        while not predicate():
            await asyncio.sleep(0.005)
