"""`babi send` and `babi motion`: drive a body directly, without the daemon."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys

from babi.config import SerialConfig
from babi.events import CodeSent
from babi.motions import MotionLibrary
from babi.protocol import MotorCode
from babi.scheduler import MotionScheduler, Outcome, SchedulerConfig
from babi.transport import Transport
from babi.transport.serial import SerialTransport


def register(subparsers: argparse._SubParsersAction) -> None:
    send = subparsers.add_parser("send", help="send one motor code (e.g. 00002+) to the body")
    send.add_argument("code", help="six characters: five motor digits (0 stop, 2 forward, 1 reverse) and '+'")
    _transport_args(send)
    send.set_defaults(func=_send)

    motion = subparsers.add_parser("motion", help="play a motion (open, close, dance, ...) on the body")
    motion.add_argument("name", nargs="?", help="motion name; omit with --list")
    motion.add_argument("--list", action="store_true", help="list the motions and exit")
    motion.add_argument(
        "--motions", action="append", default=[], metavar="FILE", help="extra motion file (TOML); repeatable"
    )
    motion.add_argument(
        "--keepalive",
        type=float,
        default=SchedulerConfig().keepalive_s,
        metavar="S",
        help="re-send the held code every S seconds during long holds (0: off)",
    )
    _transport_args(motion)
    motion.set_defaults(func=_motion)


def _transport_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--port", help="serial port of the chip (or the emulator's pty); default: the in-process emulator"
    )
    parser.add_argument("--baud", type=int, default=SerialConfig().baudrate, help="baud rate (default 9600)")


def _transport(args: argparse.Namespace) -> Transport:
    if args.port:
        return SerialTransport(SerialConfig(port=args.port, baudrate=args.baud))
    from babi.transport.emulator import EmulatorTransport

    return EmulatorTransport()


def _send(args: argparse.Namespace) -> int:
    code = MotorCode.parse(args.code)

    async def run() -> None:
        transport = _transport(args)
        await transport.open()
        try:
            await transport.send(code)
            print(code, flush=True)
        finally:
            await transport.close()

    asyncio.run(run())
    return 0


def _motion(args: argparse.Namespace) -> int:
    library = MotionLibrary.builtin()
    for path in args.motions:
        library.load_file(path)
    if args.list or not args.name:
        for name, motion in sorted(library.items()):
            print(f"{name:12} {motion.duration_ms / 1000:5.1f} s  {motion.description}")
        return 0 if args.list else 2
    motion = library[args.name]

    async def run() -> int:
        transport = _transport(args)
        await transport.open()
        scheduler = MotionScheduler(transport, config=SchedulerConfig(keepalive_s=args.keepalive))

        def show(event: CodeSent) -> None:
            print(f"{event.code}{'  (keepalive)' if event.keepalive else ''}", flush=True)

        scheduler.bus.add_listener(show, CodeSent)
        try:
            async with scheduler:
                run = await scheduler.play(motion)
                result = await run.wait()
        finally:
            await transport.close()
        if result.outcome is not Outcome.FINISHED:
            print(f"babi: motion {motion.name} aborted: {result.reason}", file=sys.stderr)
            return 1
        state = getattr(transport, "state", None)
        if callable(state):
            print(json.dumps(state()), file=sys.stderr)
        return 0

    return asyncio.run(run())
