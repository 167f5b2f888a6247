"""The motion scheduler: plays motions on the event loop and streams their codes.

The chip holds a code until the next one, so every bit of motion timing is here. Steps are
timed by absolute deadlines on the loop clock (``t0 + offset``), so a late wake-up never
pushes later steps back; concurrent tracks are merged into one stream by
`Motion.timeline`. Whatever ends a motion - its last step, `stop()`, a newer motion, a
shutdown or a dead link - the last code the scheduler sends is ``00000+``.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import itertools
import logging
from dataclasses import dataclass, field
from pathlib import Path

from babi.errors import MotionError, TransportError
from babi.events import CodeSent, EventBus, MotionAborted, MotionFinished, MotionStarted
from babi.motions import Motion
from babi.protocol import STOP, MotorCode
from babi.speech.player import AudioPlayer, NullPlayer
from babi.tasks import Spawn, spawn_task
from babi.transport import Transport

log = logging.getLogger(__name__)


class Policy(enum.Enum):
    """What a new motion does to the one that is playing."""

    PREEMPT = "preempt"
    QUEUE = "queue"


@dataclass(frozen=True, slots=True)
class SchedulerConfig:
    keepalive_s: float = 1.0
    """Re-send the current code during holds longer than this (0: never); keeps the chip's
    watchdog (2 s on the emulator) from stopping a long hold."""
    policy: Policy = Policy.PREEMPT
    max_queue: int = 8
    """With the queue policy, motions waiting beyond this are refused as busy."""
    spin_s: float = 0.002
    """The last this-many seconds before a step are waited by yielding to the loop instead
    of sleeping: epoll rounds sleeps up to whole milliseconds, which alone would cost ~1 ms
    per step. 0 for a virtual clock (tests), where only sleeping advances time."""


class Outcome(enum.Enum):
    FINISHED = "finished"
    ABORTED = "aborted"


@dataclass(frozen=True, slots=True)
class RunResult:
    outcome: Outcome
    reason: str = ""


@dataclass(eq=False)
class MotionRun:
    """A handle on one requested motion: await `wait()` for how it ended."""

    motion: Motion
    run_id: int
    result: asyncio.Future[RunResult] = field(repr=False)

    async def wait(self) -> RunResult:
        return await asyncio.shield(self.result)

    @property
    def done(self) -> bool:
        return self.result.done()


class MotionBusyError(MotionError):
    """The queue of waiting motions is full."""


class MotionScheduler:
    """Owns the transport's code stream: nothing else should send codes while it runs."""

    def __init__(
        self,
        transport: Transport,
        *,
        bus: EventBus | None = None,
        player: AudioPlayer | None = None,
        config: SchedulerConfig | None = None,
        spawn: Spawn = spawn_task,
    ) -> None:
        self.transport = transport
        self.bus = bus or EventBus()
        self.player: AudioPlayer = player or NullPlayer()
        self.config = config or SchedulerConfig()
        self._queue: asyncio.Queue[MotionRun] = asyncio.Queue()
        self._current: MotionRun | None = None
        self._current_task: asyncio.Task[None] | None = None
        self._worker: asyncio.Task[None] | None = None
        self._send_lock = asyncio.Lock()
        self._ids = itertools.count(1)
        self.last_code: MotorCode | None = None
        self._spawn = spawn

    # --- lifecycle --------------------------------------------------------------------

    async def start(self) -> None:
        if self._worker is None:
            self._worker = self._spawn(self._work(), "scheduler")

    async def close(self) -> None:
        """Abort everything, leave the motors stopped and end the worker."""
        was_running = await self._abort_all(reason="shutdown")
        if not was_running and (self.last_code is None or not self.last_code.is_stop):
            await self._send_stop()
        if self._worker is not None:
            self._worker.cancel()
            await asyncio.wait({self._worker})
            self._worker = None

    async def __aenter__(self) -> MotionScheduler:
        await self.start()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.close()

    # --- requests ---------------------------------------------------------------------

    @property
    def current(self) -> MotionRun | None:
        return self._current

    @property
    def queued(self) -> int:
        return self._queue.qsize()

    async def play(self, motion: Motion, *, policy: Policy | None = None) -> MotionRun:
        """Schedule `motion`; with the preempt policy the playing motion is aborted first."""
        if self._worker is None:
            raise MotionError("the motion scheduler is not running")
        policy = policy or self.config.policy
        loop = asyncio.get_running_loop()
        run = MotionRun(motion=motion, run_id=next(self._ids), result=loop.create_future())
        if policy is Policy.PREEMPT:
            await self._abort_all(reason=f"preempted by {motion.name}")
        elif self._queue.qsize() >= self.config.max_queue:
            raise MotionBusyError(f"busy: {self._queue.qsize()} motions are already waiting; say stop or try again")
        self._queue.put_nowait(run)
        return run

    async def stop(self, *, reason: str = "stop") -> None:
        """Abort the playing motion and every queued one, and stop the motors at once."""
        was_running = await self._abort_all(reason=reason)
        if not was_running:
            await self._send_stop()

    async def abort(self, *, reason: str) -> None:
        """Abort everything without a stop of its own (the link is gone; see `LinkSupervisor`)."""
        await self._abort_all(reason=reason)

    async def send_stop(self) -> None:
        """Send ``00000+`` now; a failure raises (the link supervisor's first code after a connect)."""
        await self._send(STOP, run=None, scheduled=None)

    # --- internals --------------------------------------------------------------------

    async def _abort_all(self, *, reason: str) -> bool:
        while not self._queue.empty():
            run = self._queue.get_nowait()
            self._resolve(run, RunResult(Outcome.ABORTED, reason))
            self._publish_aborted(run, reason)
        task = self._current_task
        if task is None or task.done():
            return False
        task.cancel(reason)
        # The run's own cleanup sends the stop; wait for it so the caller sees motors stopped.
        # (asyncio.wait does not raise the task's cancellation, only our own.)
        await asyncio.wait({task})
        return True

    async def _work(self) -> None:
        while True:
            run = await self._queue.get()
            self._current = run
            self._current_task = task = asyncio.create_task(self._play(run), name=f"babi-motion-{run.motion.name}")
            try:
                await asyncio.wait({task})
            finally:
                if not task.done():
                    # The worker itself is being cancelled: the motion must not outlive it,
                    # and its own cleanup is what leaves the motors at 00000+.
                    task.cancel("scheduler stopped")
                    await asyncio.wait({task})
                self._current = None
                self._current_task = None

    async def _play(self, run: MotionRun) -> None:
        loop = asyncio.get_running_loop()
        motion = run.motion
        timeline = motion.timeline()
        t0 = loop.time()
        self.bus.publish(MotionStarted(t=t0, motion=motion.name, run_id=run.run_id))
        audio = [
            asyncio.create_task(self._play_audio(track.audio), name=f"babi-audio-{track.name}")
            for track in motion.audio_tracks
            if track.audio is not None
        ]
        reason = ""
        try:
            for offset_ms, code in timeline:
                deadline = t0 + offset_ms / 1000
                await self._hold_until(deadline, run)
                await self._send(code, run=run, scheduled=deadline)
        except asyncio.CancelledError as exc:
            reason = _cancel_reason(exc) or "cancelled"
            raise
        except TransportError as exc:
            reason = f"link error: {exc}"
            log.warning("motion %s aborted: %s", motion.name, exc)
        finally:
            for task in audio:
                task.cancel()
            if audio:
                await asyncio.gather(*audio, return_exceptions=True)
                with contextlib.suppress(Exception):
                    await self.player.stop()
            if reason:
                await self._send_stop(run=run)
                self._resolve(run, RunResult(Outcome.ABORTED, reason))
                self._publish_aborted(run, reason)
            else:
                self._resolve(run, RunResult(Outcome.FINISHED))
                self.bus.publish(MotionFinished(t=loop.time(), motion=motion.name, run_id=run.run_id))

    async def _hold_until(self, deadline: float, run: MotionRun) -> None:
        """Sleep to `deadline`, re-sending the held code every keepalive interval."""
        loop = asyncio.get_running_loop()
        keepalive = self.config.keepalive_s
        while True:
            now = loop.time()
            if now >= deadline:
                return
            held = self.last_code
            if keepalive <= 0 or held is None or held.is_stop or deadline - now <= keepalive:
                await self._sleep_until(deadline)
                return
            await asyncio.sleep(keepalive)
            if loop.time() < deadline - 1e-4:
                await self._send(held, run=run, scheduled=None, keepalive=True)

    async def _sleep_until(self, deadline: float) -> None:
        loop = asyncio.get_running_loop()
        spin = self.config.spin_s
        remaining = deadline - loop.time()
        if remaining > spin:
            await asyncio.sleep(remaining - spin)
        for _ in range(20_000):
            if loop.time() >= deadline:
                return
            await asyncio.sleep(0)
        # A clock that does not move while we yield is virtual: only a sleep advances it.
        await asyncio.sleep(max(0.0, deadline - loop.time()))

    async def _play_audio(self, path: Path) -> None:
        try:
            await self.player.play(path)
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            log.warning("audio track %s failed: %s", path, exc)

    async def _send(
        self,
        code: MotorCode,
        *,
        run: MotionRun | None,
        scheduled: float | None,
        keepalive: bool = False,
    ) -> None:
        async with self._send_lock:
            await self.transport.send(code)
            self.last_code = code
        self.bus.publish(
            CodeSent(
                t=asyncio.get_running_loop().time(),
                code=code,
                motion=run.motion.name if run else None,
                run_id=run.run_id if run else None,
                scheduled=scheduled,
                keepalive=keepalive,
            )
        )

    async def _send_stop(self, *, run: MotionRun | None = None) -> None:
        """Send ``00000+``; shielded so a second cancellation cannot leave a motor running."""
        if not self.transport.is_connected:
            # The link supervisor sends the stop first thing after it reconnects.
            self.last_code = None
            return
        try:
            await asyncio.shield(self._send(STOP, run=run, scheduled=None))
        except TransportError as exc:
            log.warning("could not send the stop code: %s", exc)
            self.last_code = None

    def _resolve(self, run: MotionRun, result: RunResult) -> None:
        if not run.result.done():
            run.result.set_result(result)

    def _publish_aborted(self, run: MotionRun, reason: str) -> None:
        self.bus.publish(
            MotionAborted(
                t=asyncio.get_running_loop().time(),
                motion=run.motion.name,
                run_id=run.run_id,
                reason=reason,
            )
        )


def _cancel_reason(exc: asyncio.CancelledError) -> str:
    return str(exc.args[0]) if exc.args else ""
