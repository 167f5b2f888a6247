"""`babi config defaults|check`: the documented defaults, and a config file checked as babi run would."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("config", help="print the documented defaults or check a config file")
    sub = parser.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    defaults = sub.add_parser("defaults", help="print config.toml with every key and its default")
    defaults.set_defaults(func=_defaults)
    check = sub.add_parser("check", help="load FILE as `babi run --config FILE` would; print ok or the error")
    check.add_argument("file", type=Path)
    check.set_defaults(func=_check)


def _defaults(args: argparse.Namespace) -> int:
    from babi.service import defaults_text

    sys.stdout.write(defaults_text())
    return 0


def _check(args: argparse.Namespace) -> int:
    from babi.config import load_config

    load_config(args.file)
    print(f"{args.file}: ok")
    return 0
