"""Link supervision: keep the transport connected, and never let a drop leave a motor running.

One supervisor serves every transport (serial, BLE, emulator). It sees a disconnect at once
(the transport's lost callback), aborts the running motion, reconnects with exponential
backoff and jitter (aioesphomeapi's approach, capped by config), and sends ``00000+`` as
the first code after every reconnect, before any motion may play. bleak's maintainers leave
reconnecting to the application (bleak#82); this is that application side.
"""

from __future__ import annotations

import asyncio
import enum
import logging
import random
from dataclasses import dataclass

from babi.errors import TransportError
from babi.events import EventBus, LinkStateChanged
from babi.scheduler import MotionScheduler
from babi.tasks import Spawn, spawn_task
from babi.transport import Transport

log = logging.getLogger(__name__)


class LinkState(enum.Enum):
    CONNECTING = "connecting"
    CONNECTED = "connected"
    LOST = "lost"
    CLOSED = "closed"


@dataclass(frozen=True, slots=True)
class Backoff:
    initial_s: float = 0.5
    max_s: float = 30.0
    jitter: float = 0.2

    def delay(self, attempt: int, rng: random.Random) -> float:
        """Wait before retry `attempt` (0-based): initial * 2^attempt, capped, jittered."""
        base = min(self.initial_s * float(2 ** min(attempt, 30)), self.max_s)
        return base * rng.uniform(1 - self.jitter, 1 + self.jitter)


class LinkSupervisor:
    def __init__(
        self,
        transport: Transport,
        scheduler: MotionScheduler,
        bus: EventBus,
        *,
        backoff: Backoff | None = None,
        rng: random.Random | None = None,
        spawn: Spawn = spawn_task,
    ) -> None:
        self.transport = transport
        self.scheduler = scheduler
        self.bus = bus
        self.backoff = backoff or Backoff()
        self.rng = rng or random.Random()
        self.state = LinkState.CLOSED
        self.detail = ""
        self.attempts = 0
        self.reconnects = 0
        self.connected_event = asyncio.Event()
        self._lost = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._spawn = spawn

    @property
    def connected(self) -> bool:
        return self.state is LinkState.CONNECTED and self.transport.is_connected

    async def start(self) -> None:
        self.transport.set_lost_callback(self._on_lost)
        self._task = self._spawn(self._run(), "link")

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.wait({self._task})
            self._task = None
        self.transport.set_lost_callback(None)
        try:
            await self.transport.close()
        finally:
            self._set(LinkState.CLOSED, "")

    async def wait_connected(self, timeout: float | None = None) -> bool:
        try:
            async with asyncio.timeout(timeout):
                await self.connected_event.wait()
        except TimeoutError:
            return False
        return True

    def status(self) -> dict[str, object]:
        return {
            "transport": self.transport.name,
            "state": self.state.value,
            "detail": self.detail,
            "reconnects": self.reconnects,
        }

    def _on_lost(self, exc: BaseException | None) -> None:
        self.detail = str(exc) if exc else "link closed"
        self._lost.set()

    def _set(self, state: LinkState, detail: str) -> None:
        if state is self.state and detail == self.detail:
            return
        self.state = state
        self.detail = detail
        if state is LinkState.CONNECTED:
            self.connected_event.set()
        else:
            self.connected_event.clear()
        loop = asyncio.get_running_loop()
        self.bus.publish(
            LinkStateChanged(t=loop.time(), transport=self.transport.name, state=state.value, detail=detail)
        )

    async def _run(self) -> None:
        first = True
        while True:
            self._set(LinkState.CONNECTING, self.detail if not first else "")
            try:
                await self.transport.open()
            except Exception as exc:
                if not isinstance(exc, TransportError) and self.attempts == 0:
                    # A plugin transport's bug must not end supervision: say so loudly, retry.
                    log.error("transport %s failed to open with %r", self.transport.name, exc, exc_info=exc)
                delay = self.backoff.delay(self.attempts, self.rng)
                self.attempts += 1
                if self.attempts == 1 or self.attempts % 10 == 0:
                    log.warning(
                        "cannot reach the body (%s); retrying in %.1f s (attempt %d)", exc, delay, self.attempts
                    )
                self._set(LinkState.CONNECTING, str(exc))
                await asyncio.sleep(delay)
                continue
            self._lost.clear()
            try:
                await self.scheduler.send_stop()
            except TransportError as exc:
                self._on_lost(exc)
            if not self._lost.is_set() and self.transport.is_connected:
                if not first:
                    self.reconnects += 1
                    log.info("body link %s is back after %d attempt(s)", self.transport.name, self.attempts + 1)
                self.attempts = 0
                first = False
                self._set(LinkState.CONNECTED, "")
                await self._lost.wait()
            self._set(LinkState.LOST, self.detail)
            log.warning("body link %s lost: %s", self.transport.name, self.detail)
            await self.scheduler.abort(reason=f"link lost: {self.detail}")
            try:
                await self.transport.close()
            except Exception as exc:  # closing a dead link may fail in many ways; it is gone anyway
                log.debug("closing the lost link: %s", exc)
            delay = self.backoff.delay(self.attempts, self.rng)
            self.attempts += 1
            await asyncio.sleep(min(delay, self.backoff.initial_s))
