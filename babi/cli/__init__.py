"""The `babi` command line.

Each module in this package adds one group of subcommands through
``register(subparsers)``; `main` finds them all, so a new command group needs no edit
here. A handler gets the parsed arguments and returns the exit code.

A command that talks to the daemon must start fast (`babi say open` is answered by the
daemon in about a millisecond), so `main` imports only the module of the command it was
given when `FAST` names it, and the modules import their heavy parts inside the handlers.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Iterable, Sequence

from babi import __version__
from babi.errors import BabiError

FAST = {
    "run": "daemon",
    "say": "daemon",
    "status": "daemon",
    "stop": "daemon",
    "reminders": "reminders",
}
"""Commands whose module is imported alone; any other command loads every module."""

CLIENTS = ("say", "status", "stop", "reminders")
"""Commands that only ask the daemon: they log nothing, so they do not set logging up."""


def _modules(only: str | None) -> Iterable[str]:
    if only in FAST:
        return [FAST[only]]
    import pkgutil

    return sorted(info.name for info in pkgutil.iter_modules(__path__) if not info.name.startswith("_"))


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="babi",
        description="Host software for the BaBi transformable phone robot.",
    )
    parser.add_argument("--version", action="version", version=f"babi {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _modules(only):
        module = importlib.import_module(f"{__name__}.{name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((arg for arg in argv if not arg.startswith("-")), None)
    parser = build_parser(only=command)
    args = parser.parse_args(argv)
    if command not in CLIENTS or args.verbose:
        import logging

        from babi.logs import setup_logging

        setup_logging(max(logging.WARNING - 10 * args.verbose, logging.DEBUG))
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    try:
        return int(func(args) or 0)
    except BabiError as exc:
        print(f"babi: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # `babi status | head -1`: the reader left; say nothing more, as cat and ls do.
        _quiet_stdout()
        return 0


def _quiet_stdout() -> None:
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass


if __name__ == "__main__":
    sys.exit(main())
