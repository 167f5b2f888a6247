"""`babi scan`: list nearby BLE devices, to find the robot's address for the config."""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import sys
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from babi.transport.ble import ScannerFactory, ScanResult


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"the scan timeout must be positive, got {text}")
    return value


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "scan",
        help="list nearby BLE devices (to find the robot's address)",
        description="Listen for BLE advertisements and list the devices heard, strongest signal first. "
        "Put the robot's address in the config as transport.ble.address.",
    )
    parser.add_argument("--timeout", type=_seconds, default=5.0, metavar="S", help="seconds to listen (default 5)")
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    parser.add_argument("--adapter", default=None, help="BlueZ adapter to scan with, e.g. hci1 (default: the system's)")
    parser.set_defaults(func=handle_scan)


class ScanProgress:
    """A spinner on a terminal, two plain lines otherwise (logs, pipes, tests)."""

    def __init__(self, stream: TextIO, timeout_s: float) -> None:
        self._stream = stream
        self._timeout_s = timeout_s
        self._tty = bool(getattr(stream, "isatty", lambda: False)())
        self._frames = itertools.cycle("|/-\\")
        self._started = False

    def update(self, elapsed_s: float, devices: int) -> None:
        if self._tty:
            self._stream.write(
                f"\r{next(self._frames)} scanning {elapsed_s:4.1f}/{self._timeout_s:g} s, {devices} device(s) heard"
            )
        elif not self._started:
            self._stream.write(f"scanning for BLE devices for {self._timeout_s:g} s...\n")
        self._started = True
        self._stream.flush()

    def finish(self, devices: int | None) -> None:
        if self._tty and self._started:
            self._stream.write("\r\033[K")
        if devices is not None:
            self._stream.write(f"scan done: {devices} device(s) heard\n")
        self._stream.flush()


def format_table(results: list[ScanResult]) -> str:
    rows = [("RSSI", "ADDRESS", "NAME", "MODULE")] + [
        (
            f"{r.rssi} dBm" if r.rssi is not None else "?",
            r.address,
            r.name or "(no name)",
            r.module or "",
        )
        for r in results
    ]
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join(
        "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=False)).rstrip() for row in rows
    )


def handle_scan(
    args: argparse.Namespace,
    *,
    scanner_factory: ScannerFactory | None = None,
    stdout: TextIO | None = None,
    stderr: TextIO | None = None,
) -> int:
    """Scan and print; Bluetooth stack problems raise `TransportError` (main prints it, exit 1)."""
    from babi.transport.ble import scan

    out = stdout or sys.stdout
    err = stderr or sys.stderr
    progress = ScanProgress(err, args.timeout)
    found: int | None = None
    kwargs: dict[str, Any] = {} if scanner_factory is None else {"scanner_factory": scanner_factory}
    try:
        results = asyncio.run(scan(args.timeout, adapter=args.adapter, progress=progress.update, **kwargs))
        found = len(results)
    finally:
        progress.finish(found)
    if args.json:
        json.dump([r.as_dict() for r in results], out, indent=2)
        out.write("\n")
    elif results:
        out.write(format_table(results) + "\n")
    else:
        err.write(
            f"no BLE device heard in {args.timeout:g} s; is the robot powered on and not connected to "
            f"another host (a phone app)? HC-05 modules are classic Bluetooth and do not show here "
            f"(see docs/ble.md)\n"
        )
    return 0
