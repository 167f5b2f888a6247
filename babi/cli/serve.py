"""`babi serve asr|tts`: babi's recognizer or voice as a Wyoming service.

For a second BaBi (``[voice.asr] backend = "wyoming"``, ``[speech] engine = "wyoming"``)
or Home Assistant's Wyoming integration to use this host's model; see docs/integrations.md.
"""

from __future__ import annotations

import argparse
import asyncio
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "serve",
        help="offer babi's recognizer (asr) or voice (tts) as a Wyoming service",
        description="Serve babi's vosk recognizer or espeak-ng voice over the Wyoming protocol "
        "(Home Assistant's voice services) until SIGTERM or Ctrl-C.",
    )
    p.add_argument("service", choices=["asr", "tts"])
    p.add_argument(
        "--uri",
        help="tcp://HOST:PORT or unix://PATH (default tcp://127.0.0.1:10300 for asr, tcp://127.0.0.1:10200 "
        "for tts; use tcp://0.0.0.0:PORT for other machines)",
    )
    p.add_argument("--config", help="babi config: [voice.asr] model and language, [speech] voice and rate")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from babi.config import load_config
    from babi.wyoming.server import DEFAULT_URIS, serve

    config = load_config(args.config)
    asyncio.run(serve(args.service, config, args.uri or DEFAULT_URIS[args.service], out=sys.stdout))
    return 0
