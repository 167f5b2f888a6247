"""Command line of the emulator, shared by ``python -m firmware_emulator`` and ``babi emulator``."""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from babi.errors import BabiError, ConfigError
from firmware_emulator.render import RENDER_SUFFIXES

if TYPE_CHECKING:
    from firmware_emulator.emulator import Emulator


def _box(text: str) -> tuple[float, float]:
    try:
        x, y = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--box wants X,Y in metres (e.g. 0.3,0), got {text!r}") from None
    return x, y


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--pty",
        action="store_true",
        required=True,
        help="serve on a pseudo-terminal (prints 'pty: /dev/pts/N' first); the only mode",
    )
    parser.add_argument("--log", metavar="FILE", type=Path, help="JSON-lines frame log")
    parser.add_argument("--render", metavar="FILE", type=Path, help="draw the trajectory at exit (.png or .svg)")
    parser.add_argument(
        "--watchdog",
        metavar="S",
        type=float,
        default=2.0,
        help="stop motors after S seconds without a frame (0 disables; default 2)",
    )
    parser.add_argument("--link", metavar="PATH", type=Path, help="also make PATH a symlink to the pty")
    parser.add_argument("--step-hz", metavar="HZ", type=float, default=500.0, help="physics rate (default 500)")
    parser.add_argument(
        "--box",
        metavar="X,Y",
        type=_box,
        action="append",
        default=[],
        help="put a free box of the robot's size and weight at X,Y metres (repeatable)",
    )


def run(args: argparse.Namespace) -> int:
    from firmware_emulator.emulator import Emulator
    from firmware_emulator.framelog import FrameLog
    from firmware_emulator.render import render

    if args.render is not None and args.render.suffix.lower() not in RENDER_SUFFIXES:
        raise ConfigError(f"--render {str(args.render)!r}: use a .png or .svg file name")
    if args.watchdog < 0:
        raise ConfigError(f"--watchdog {args.watchdog}: must be >= 0 (0 disables)")
    if args.step_hz <= 0:
        raise ConfigError(f"--step-hz {args.step_hz}: must be > 0")
    frame_log = FrameLog(args.log) if args.log is not None else None
    try:
        emulator = Emulator(watchdog_s=args.watchdog, log=frame_log, start_time=time.monotonic(), step_hz=args.step_hz)
        for x, y in args.box:
            emulator.body.add_box(x_m=x, y_m=y)
        asyncio.run(_serve(emulator, args.link))
        state = emulator.state()
        print(
            f"emulator: {emulator.frame_count} frames, {emulator.malformed_count} discarded runs, "
            f"{state['t']:.1f} s; at x={state['x_m']:.3f} m y={state['y_m']:.3f} m "
            f"heading={state['heading_deg']:.1f} deg height={state['height_mm']:.0f} mm",
            file=sys.stderr,
        )
        if args.render is not None:
            render(emulator, args.render)
            print(f"emulator: rendered {args.render}", file=sys.stderr)
    finally:
        if frame_log is not None:
            frame_log.close()
    return 0


async def _serve(emulator: Emulator, link: Path | None) -> None:
    from firmware_emulator.pty_server import serve_pty

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    try:
        await serve_pty(emulator, link=link, stop=stop, ready=_announce)
    finally:
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(signum)


def _announce(path: str) -> None:
    print(f"pty: {path}", flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m firmware_emulator",
        description="Emulate BaBi's motor chip and body behind a pseudo-terminal.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0)
    add_arguments(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=max(logging.WARNING - 10 * args.verbose, logging.DEBUG),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return run(args)
    except BabiError as exc:
        print(f"firmware_emulator: {exc}", file=sys.stderr)
        return 1
