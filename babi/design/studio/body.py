"""The standalone studio's body: an in-process emulator behind babi's own motion scheduler.

When no daemon runs, `babi design studio` still lets the designer play a candidate's motion:
on this emulated body, through the same `MotionScheduler` the daemon uses, in real time. It
starts closed, like the robot in its dock; the studio's Open button plays the thesis' open
motion on it.
"""

from __future__ import annotations

from typing import Any

from babi.errors import MotionError
from babi.events import EventBus
from babi.form import form_of
from babi.motions import Motion
from babi.scheduler import MotionScheduler, Outcome
from babi.transport.emulator import EmulatorTransport
from firmware_emulator.emulator import Emulator


class EmulatorBody:
    def __init__(self, emulator: Emulator | None = None) -> None:
        self.transport = EmulatorTransport(emulator or Emulator(watchdog_s=0.0))
        self.scheduler = MotionScheduler(self.transport, bus=EventBus())

    async def start(self) -> None:
        await self.transport.open()
        await self.scheduler.start()

    async def aclose(self) -> None:
        try:
            await self.scheduler.close()
        finally:
            await self.transport.close()

    async def __aenter__(self) -> EmulatorBody:
        await self.start()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.aclose()

    def state(self) -> dict[str, Any]:
        return self.transport.state()

    def is_open(self) -> bool:
        return form_of(self.transport.state()) == "open"

    async def play(self, motion: Motion) -> None:
        run = await self.scheduler.play(motion)
        result = await run.wait()
        if result.outcome is not Outcome.FINISHED:
            raise MotionError(f"motion {motion.name} was aborted: {result.reason}")
