"""The body as the rest of babi sees it: a motion library, a scheduler, a supervised link and
its form (open or closed, from the transform motions it finished)."""

from __future__ import annotations

import random
from typing import Any

from babi.config import Config
from babi.errors import ConfigError, MotionError
from babi.events import EventBus
from babi.form import BodyPosture
from babi.link import Backoff, LinkSupervisor
from babi.motions import Motion, MotionLibrary
from babi.scheduler import MotionRun, MotionScheduler, Outcome, Policy, SchedulerConfig
from babi.speech.player import AudioPlayer
from babi.tasks import Spawn, spawn_task
from babi.transport import Transport

TransportFactory = Any
"""``factory(config: Config) -> Transport``; plugins register more by name."""


class Body:
    def __init__(
        self,
        transport: Transport,
        motions: MotionLibrary,
        bus: EventBus,
        *,
        player: AudioPlayer | None = None,
        scheduler_config: SchedulerConfig | None = None,
        backoff: Backoff | None = None,
        rng: random.Random | None = None,
        spawn: Spawn = spawn_task,
    ) -> None:
        self.transport = transport
        self.motions = motions
        self.bus = bus
        self.scheduler = MotionScheduler(transport, bus=bus, player=player, config=scheduler_config, spawn=spawn)
        self.link = LinkSupervisor(transport, self.scheduler, bus, backoff=backoff, rng=rng, spawn=spawn)
        self.posture = BodyPosture(bus)

    async def start(self) -> None:
        await self.scheduler.start()
        await self.link.start()

    async def close(self) -> None:
        try:
            await self.scheduler.close()
        finally:
            self.posture.close()
            await self.link.close()

    @property
    def body_connected(self) -> bool:
        return self.link.connected

    @property
    def busy(self) -> bool:
        return self.scheduler.current is not None or self.scheduler.queued > 0

    async def play_motion(self, name: str, *, preempt: bool | None = None) -> MotionRun:
        """`preempt` True aborts the playing motion, False queues behind it, None: ``motion.policy``."""
        policy = None if preempt is None else (Policy.PREEMPT if preempt else Policy.QUEUE)
        return await self.scheduler.play(self.motions[name], policy=policy)

    async def stop_motion(self) -> None:
        await self.scheduler.stop()

    def is_open(self) -> bool:
        """In the open form: the last transform motion that ended was an open that finished."""
        return self.posture.is_open

    async def play(self, motion: Motion) -> None:
        """Play a motion that is not in the library (a design studio's candidate) to its end."""
        run = await self.scheduler.play(motion, policy=Policy.QUEUE)
        result = await run.wait()
        if result.outcome is not Outcome.FINISHED:
            raise MotionError(f"motion {motion.name} was aborted: {result.reason}")

    def status(self) -> dict[str, object]:
        current = self.scheduler.current
        status: dict[str, object] = {
            "link": self.link.status(),
            "motion": current.motion.name if current else None,
            "queued": self.scheduler.queued,
            "last_code": str(self.scheduler.last_code) if self.scheduler.last_code else None,
            "form": self.posture.state,
        }
        state = getattr(self.transport, "state", None)
        if callable(state):
            status["emulator"] = state()
        return status


def scheduler_config(config: Config) -> SchedulerConfig:
    return SchedulerConfig(
        keepalive_s=config.motion.keepalive_s,
        policy=Policy(config.motion.policy),
        max_queue=config.motion.max_queue,
    )


def backoff(config: Config) -> Backoff:
    link = config.transport.link
    if link.backoff_max_s < link.backoff_initial_s:
        raise ConfigError("transport.link.backoff_max_s must be >= transport.link.backoff_initial_s")
    return Backoff(initial_s=link.backoff_initial_s, max_s=link.backoff_max_s, jitter=link.backoff_jitter)
