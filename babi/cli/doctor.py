"""`babi doctor`: one line per part, ok or what is wrong and the exact fix."""

from __future__ import annotations

import argparse
import asyncio
import json
from dataclasses import asdict
from pathlib import Path

from babi.config import load_config


def register(subparsers: argparse._SubParsersAction) -> None:
    doctor = subparsers.add_parser("doctor", help="check the model, microphone, speech, body link and chat backend")
    doctor.add_argument("--config", type=Path, help="config file to check (default: embedded defaults)")
    doctor.add_argument("--port", help="check this serial port as the body's link")
    doctor.add_argument("--socket", help="control socket of the daemon to look for")
    doctor.add_argument("--json", action="store_true")
    doctor.set_defaults(func=_doctor)


def _doctor(args: argparse.Namespace) -> int:
    from babi.doctor import run_checks

    config = load_config(args.config)
    findings = asyncio.run(run_checks(config, port=args.port, socket=args.socket))
    if args.json:
        print(json.dumps([asdict(f) for f in findings]))
    else:
        for finding in findings:
            print(finding.line())
    return 1 if any(not f.ok and not f.optional for f in findings) else 0
