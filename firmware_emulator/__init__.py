"""An emulator of BaBi's motor chip and body (SPEC 5): the byte stream the real chip gets
goes in, a pymunk body moves, every frame is logged with its time.

In-process (virtual time)::

    emu = Emulator()
    emu.feed(b"00002+", t=0.0)
    emu.advance(0.3)
    emu.state()["upper_joint_deg"]   # 30.0

Behind a pty (real time): ``python -m firmware_emulator --pty --log frames.jsonl``.
"""

from __future__ import annotations

import importlib
from typing import Any

# Exports load on first use, so ``babi --help`` does not pay for pymunk.
_EXPORTS = {
    "Body": "body",
    "BodyParams": "body",
    "JointSpec": "body",
    "PushBox": "body",
    "Chip": "chip",
    "ChipEvent": "chip",
    "Frame": "chip",
    "Garbage": "chip",
    "Emulator": "emulator",
    "FrameLog": "framelog",
    "read_log": "framelog",
    "PtyServer": "pty_server",
    "serve_pty": "pty_server",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'firmware_emulator' has no attribute {name!r}")
    return getattr(importlib.import_module(f"firmware_emulator.{module}"), name)
