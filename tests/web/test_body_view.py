"""The body the live view draws: the emulator itself, or a shadow fed the codes a real body got."""

from __future__ import annotations

import asyncio

from babi.events import CodeSent, EventBus
from babi.protocol import MotorCode
from babi.transport.emulator import EmulatorTransport
from babi.web.body_view import EmulatedBodyView, ShadowBodyView, body_view
from firmware_emulator.emulator import Emulator


async def test_the_shadow_moves_as_an_emulator_fed_the_same_codes_at_the_same_times() -> None:
    bus = EventBus()
    shadow = body_view(object(), bus, watchdog_s=2.0)
    assert isinstance(shadow, ShadowBodyView) and shadow.source == "shadow"
    reference = Emulator()
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    for code, hold in (("01000+", 0.3), ("00100+", 0.3), ("00002+", 0.2), ("00000+", 0.1)):
        now = loop.time()
        bus.publish(CodeSent(t=now, code=MotorCode.parse(code), motion="test", run_id=1))
        reference.feed(code.encode(), now - t0)
        await asyncio.sleep(hold)
    state = shadow.state()
    reference.advance(state["t"])
    expected = reference.state()
    for key in ("x_m", "y_m", "heading_deg", "upper_joint_deg"):
        assert abs(state[key] - expected[key]) < 1e-3, key
    assert abs(state["x_m"]) > 0.01 and state["upper_joint_deg"] > 10
    assert len(shadow.trail()) > 10
    shadow.close()
    bus.publish(CodeSent(t=loop.time(), code=MotorCode.parse("01200+"), motion="test", run_id=2))
    assert shadow.emulator.motors == MotorCode.parse("00000+")  # closed: it hears nothing more


async def test_the_in_process_emulator_is_its_own_view() -> None:
    transport = EmulatorTransport(Emulator())
    await transport.open()
    view = body_view(transport, EventBus(), watchdog_s=2.0)
    assert isinstance(view, EmulatedBodyView) and view.source == "emulator"
    assert view.params()["length_mm"] == 160.0 and view.params()["upper_joint_max_deg"] == 90.0
    await transport.send(MotorCode.parse("01200+"))
    await asyncio.sleep(0.2)
    assert abs(view.state()["heading_deg"]) > 5
