"""``babi emulator``: run the chip-and-body emulator on a pty (same as ``python -m firmware_emulator``)."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    from firmware_emulator.cli import add_arguments, run

    parser: argparse.ArgumentParser = subparsers.add_parser(
        "emulator",
        help="emulate the motor chip and body behind a pseudo-terminal",
        description="Emulate BaBi's motor chip and body behind a pseudo-terminal; "
        "prints 'pty: /dev/pts/N' first, serves until SIGINT/SIGTERM.",
    )
    add_arguments(parser)
    parser.set_defaults(func=run)
