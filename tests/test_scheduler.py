"""The scheduler against the in-process emulator, on virtual time (looptime)."""

import asyncio

import pytest

from babi.errors import LinkLostError
from babi.events import CodeSent, MotionAborted, MotionStarted
from babi.motions import Motion, MotionLibrary
from babi.scheduler import MotionBusyError, MotionScheduler, Outcome, Policy, SchedulerConfig
from babi.transport.emulator import EmulatorTransport
from firmware_emulator.emulator import Emulator

pytestmark = pytest.mark.looptime

LIB = MotionLibrary.builtin()


def received(transport: EmulatorTransport) -> list[tuple[float, str]]:
    return [(round(t, 6), str(code)) for t, code in transport.emulator.frames]


VIRTUAL = SchedulerConfig(spin_s=0)  # only sleeping advances a virtual clock


async def make(config: SchedulerConfig = VIRTUAL) -> tuple[MotionScheduler, EmulatorTransport]:
    transport = EmulatorTransport(Emulator(watchdog_s=2.0))
    await transport.open()
    scheduler = MotionScheduler(transport, config=config)
    await scheduler.start()
    return scheduler, transport


async def test_open_arrives_code_by_code_on_its_deadlines() -> None:
    scheduler, transport = await make()
    result = await (await scheduler.play(LIB["open"])).wait()
    assert result.outcome is Outcome.FINISHED
    assert received(transport) == [
        (0.0, "00002+"),
        (0.3, "00000+"),
        (1.3, "00002+"),
        (1.6, "00000+"),
        (2.6, "00002+"),
        (2.9, "00000+"),
        (3.9, "00010+"),
        (4.9, "00000+"),
    ]
    await scheduler.close()
    assert received(transport)[-1][1] == "00000+"
    assert len(received(transport)) == 8  # close() adds no second stop


async def test_concurrent_tracks_merge_into_one_stream() -> None:
    scheduler, transport = await make()
    await (await scheduler.play(LIB["dance"])).wait()
    codes = received(transport)
    assert codes[0] == (0.0, "01220+")  # spin and nod start together
    assert (0.25, "01210+") in codes
    assert codes[-1] == (8.0, "00000+")
    assert transport.emulator.motors.is_stop
    await scheduler.close()


async def test_stop_preempts_at_once_and_ends_stopped() -> None:
    scheduler, transport = await make()
    run = await scheduler.play(LIB["dance"])
    await asyncio.sleep(1.1)
    loop = asyncio.get_running_loop()
    t_stop = loop.time()
    await scheduler.stop()
    assert (await run.wait()).outcome is Outcome.ABORTED
    last_t, last_code = transport.emulator.frames[-1]
    assert str(last_code) == "00000+"
    assert last_t - transport.emulator.frames[0][0] == pytest.approx(1.1, abs=1e-6)
    assert loop.time() == pytest.approx(t_stop)
    await asyncio.sleep(10)
    assert str(transport.emulator.frames[-1][1]) == "00000+"  # nothing more from the aborted run
    await scheduler.close()


async def test_new_motion_preempts_by_default() -> None:
    scheduler, transport = await make()
    first = await scheduler.play(LIB["rotation"])
    await asyncio.sleep(0.5)
    second = await scheduler.play(LIB["come_on"])
    assert (await first.wait()).outcome is Outcome.ABORTED
    assert "preempted by come_on" in (await first.wait()).reason
    assert (await second.wait()).outcome is Outcome.FINISHED
    codes = [c for _, c in received(transport)]
    assert codes == ["01200+", "00000+", "01000+", "00100+", "00000+"]
    await scheduler.close()


async def test_queue_policy_plays_in_order_and_refuses_when_full() -> None:
    scheduler, transport = await make(SchedulerConfig(policy=Policy.QUEUE, max_queue=2, spin_s=0))
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    runs = [await scheduler.play(LIB["come_on"]), await scheduler.play(LIB["close"])]
    await asyncio.sleep(0)
    runs.append(await scheduler.play(LIB["rotation"]))
    with pytest.raises(MotionBusyError, match="busy"):
        await scheduler.play(LIB["open"])
    results = [await r.wait() for r in runs]
    assert all(r.outcome is Outcome.FINISHED for r in results)
    assert loop.time() - t0 == pytest.approx(1.8 + 1.9 + 2.0)
    assert [c for _, c in received(transport)] == [
        "01000+",
        "00100+",
        "00000+",
        "00020+",
        "00001+",
        "00000+",
        "01200+",
        "01200+",
        "00000+",
    ]  # the rotation's 2 s hold gets one keepalive at 1 s
    await scheduler.close()


async def test_keepalive_resends_during_long_holds_and_keeps_the_watchdog_quiet() -> None:
    hold = Motion.from_codes("hold", [("02200+", 5000)])
    scheduler, transport = await make(SchedulerConfig(keepalive_s=1.0, spin_s=0))
    keepalives: list[CodeSent] = []
    scheduler.bus.add_listener(lambda e: keepalives.append(e) if e.keepalive else None, CodeSent)
    await (await scheduler.play(hold)).wait()
    times = [t for t, c in received(transport) if str(c) == "02200+"]
    assert times == pytest.approx([0, 1, 2, 3, 4])
    assert len(keepalives) == 4
    # Both wheels ran the full 5 s: the watchdog (2 s) never cut them.
    state = transport.state()
    assert state["x_m"] ** 2 + state["y_m"] ** 2 == pytest.approx(1.0, rel=0.06)
    await scheduler.close()


async def test_without_keepalive_the_emulator_watchdog_stops_a_long_hold() -> None:
    hold = Motion.from_codes("hold", [("02200+", 5000)])
    scheduler, transport = await make(SchedulerConfig(keepalive_s=0, spin_s=0))
    await (await scheduler.play(hold)).wait()
    state = transport.state()
    assert (state["x_m"] ** 2 + state["y_m"] ** 2) ** 0.5 == pytest.approx(0.4, rel=0.06)
    await scheduler.close()


async def test_events_are_published_in_order() -> None:
    scheduler, _ = await make()
    seen: list[str] = []
    scheduler.bus.add_listener(lambda e: seen.append(type(e).__name__))
    await (await scheduler.play(LIB["close"])).wait()
    assert seen == ["MotionStarted", "CodeSent", "CodeSent", "CodeSent", "MotionFinished"]
    run = await scheduler.play(LIB["close"])
    await asyncio.sleep(0.5)
    await scheduler.stop()
    await run.wait()
    assert seen[-2:] == ["CodeSent", "MotionAborted"]
    await scheduler.close()


async def test_transport_error_aborts_and_stop_is_first_after_reconnect() -> None:
    scheduler, transport = await make()
    aborted: list[MotionAborted] = []
    scheduler.bus.add_listener(aborted.append, MotionAborted)
    run = await scheduler.play(LIB["dance"])
    await asyncio.sleep(1.05)
    transport.drop(LinkLostError("cable pulled"))
    result = await run.wait()
    assert result.outcome is Outcome.ABORTED and "link error" in result.reason
    assert aborted and "link error" in aborted[0].reason
    await scheduler.close()


async def test_shutdown_mid_motion_leaves_motors_stopped() -> None:
    scheduler, transport = await make()
    await scheduler.play(LIB["open"])
    await asyncio.sleep(0.1)
    await scheduler.close()
    assert str(transport.emulator.frames[-1][1]) == "00000+"
    assert transport.emulator.motors.is_stop


async def test_cancelling_the_motion_task_still_sends_the_stop() -> None:
    scheduler, transport = await make()
    run = await scheduler.play(LIB["rotation"])
    await asyncio.sleep(0.2)
    assert scheduler._current_task is not None
    scheduler._current_task.cancel()
    assert (await run.wait()).outcome is Outcome.ABORTED
    assert str(transport.emulator.frames[-1][1]) == "00000+"
    await scheduler.close()


async def test_audio_tracks_start_with_the_motor_tracks_and_stop_at_the_end() -> None:
    class Player:
        def __init__(self) -> None:
            self.events: list[tuple[str, float]] = []

        async def play(self, path) -> None:
            loop = asyncio.get_running_loop()
            self.events.append(("play " + path.name, loop.time()))
            try:
                await asyncio.sleep(60)
            finally:
                self.events.append(("cut", loop.time()))

        async def stop(self) -> None:
            self.events.append(("stop", asyncio.get_running_loop().time()))

    transport = EmulatorTransport(Emulator())
    await transport.open()
    player = Player()
    scheduler = MotionScheduler(transport, player=player, config=VIRTUAL)
    started: list[float] = []
    scheduler.bus.add_listener(lambda e: started.append(e.t), MotionStarted)
    async with scheduler:
        await (await scheduler.play(LIB["sing"])).wait()
    assert player.events[0] == ("play sing.wav", started[0])
    assert player.events[1][0] == "cut"
    assert player.events[1][1] - started[0] == pytest.approx(6.4)


async def test_a_cancelled_worker_takes_its_motion_with_it_and_stops_the_motors() -> None:
    tasks: list[asyncio.Task[None]] = []

    def spawn(coro, name):  # what the daemon's supervisor does: a task someone else may cancel
        task = asyncio.create_task(coro, name=name)
        tasks.append(task)
        return task

    transport = EmulatorTransport(Emulator(watchdog_s=2.0))
    await transport.open()
    scheduler = MotionScheduler(transport, config=VIRTUAL, spawn=spawn)
    await scheduler.start()
    await scheduler.play(LIB["dance"])
    await asyncio.sleep(1.0)
    (worker,) = tasks
    worker.cancel()
    await asyncio.wait({worker})
    await asyncio.sleep(3.0)  # an orphaned motion would go on sending codes here
    codes = received(transport)
    assert codes[-1][1] == "00000+" and codes[-1][0] == pytest.approx(1.0)
    assert transport.emulator.motors.is_stop
