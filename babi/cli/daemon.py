"""`babi run`, and `babi say|status|stop`, which talk to the running daemon."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from babi.client import request_sync
from babi.errors import BabiError


def register(subparsers: argparse._SubParsersAction) -> None:
    run = subparsers.add_parser("run", help="run the daemon (in a terminal or as the systemd service)")
    run.add_argument("--config", type=Path, help="config file (default: embedded defaults; see config.toml)")
    run.add_argument("--socket", help="control socket path (default: $BABI_SOCKET, the runtime dir)")
    run.add_argument("--port", help="serial port of the body; sets transport.kind = serial")
    run.add_argument(
        "--emulator-log",
        type=Path,
        metavar="FILE",
        help="write the in-process emulator's frame log (JSON lines) to FILE",
    )
    run.set_defaults(func=_run)

    say = subparsers.add_parser("say", help="tell the running daemon an utterance and print BaBi's reply")
    say.add_argument("text", nargs="+", help="what you say, e.g. open")
    say.add_argument("--json", action="store_true", help="print the whole reply as JSON")
    _client_args(say)
    say.set_defaults(func=_say)

    status = subparsers.add_parser("status", help="show the running daemon's state")
    status.add_argument("--json", action="store_true")
    _client_args(status)
    status.set_defaults(func=_status)

    stop = subparsers.add_parser("stop", help="stop the body's motion and BaBi's speech now")
    _client_args(stop)
    stop.set_defaults(func=_stop)


def _client_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--socket", help="control socket path (default: $BABI_SOCKET, the runtime dir)")
    parser.add_argument("--config", type=Path, help="config file, for daemon.socket")
    parser.add_argument("--timeout", type=_seconds, default=30.0, help="seconds to wait for the answer")


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def _socket(args: argparse.Namespace) -> Path:
    """The socket to talk to; the config file is read only when one is given (it is slow to load)."""
    if args.socket or not args.config:
        from babi.paths import find_socket

        return Path(args.socket) if args.socket else find_socket()
    from babi.config import load_config, socket_path

    return socket_path(load_config(args.config), args.socket, client=True)


def _run(args: argparse.Namespace) -> int:
    import asyncio
    import logging

    from babi.config import load_config, socket_path
    from babi.daemon import Daemon

    overrides = {"transport": {"kind": "serial", "serial": {"port": args.port}}} if args.port else None
    config = load_config(args.config, overrides=overrides)
    level = getattr(logging, config.daemon.log_level.upper())
    logging.getLogger().setLevel(min(level, logging.getLogger().level or level))
    daemon = Daemon(config, socket=socket_path(config, args.socket), emulator_log=args.emulator_log)
    asyncio.run(daemon.run())
    return daemon.exit_code


def _call(args: argparse.Namespace, payload: dict[str, Any], *, check: bool = True) -> dict[str, Any]:
    """The daemon's reply; with `check`, an ``ok: false`` reply is an error (exit 1)."""
    reply = request_sync(_socket(args), payload, timeout=args.timeout)
    if check and not reply.get("ok"):
        raise BabiError(str(reply.get("error")))
    return reply


def _say(args: argparse.Namespace) -> int:
    reply = _call(args, {"type": "say", "text": " ".join(args.text)}, check=not args.json)
    if args.json:
        print(json.dumps(reply, ensure_ascii=False))
        if not reply.get("ok"):
            print(f"babi: {reply.get('error')}", file=sys.stderr)
            return 1
    else:
        print(reply.get("reply") or f"({reply.get('command') or 'no answer'})")
    if reply.get("speech_dropped"):
        print("babi: (not spoken: BaBi's speech queue was full)", file=sys.stderr)
    return 0


def _status(args: argparse.Namespace) -> int:
    reply = _call(args, {"type": "status"})
    if args.json:
        print(json.dumps(reply, ensure_ascii=False, indent=2))
        return 0
    body = reply["body"]
    link = body["link"]
    print(f"babi {reply['version']} (pid {reply['pid']}, up {reply['uptime_s']:.0f} s) on {reply['socket']}")
    print(f"body:   {link['transport']} {link['state']}{' - ' + link['detail'] if link['detail'] else ''}")
    print(f"motion: {body['motion'] or 'idle'} (last code {body['last_code'] or '-'}, {body['queued']} queued)")
    print(f"speech: {reply['speech']['engine']}{' (speaking)' if reply['speech']['speaking'] else ''}")
    print(f"chat:   {reply['chat']['backend']}")
    if reply.get("face"):
        print(f"face:   {reply['face']['emotion']}{' (talking)' if reply['face']['speaking'] else ''}")
    due = ((reply.get("skills") or {}).get("reminders") or {}).get("next")
    if due:
        from datetime import datetime

        at = datetime.fromtimestamp(due["due"]).astimezone().strftime("%Y-%m-%d %H:%M")
        print(f"next:   {due['kind']} {due['id']} at {at}: {due['text']}")
    web = reply.get("web") or {}
    if web.get("url"):
        print(
            f"web:    {web['url']} (face page {web['url']}face){' - token required' if web.get('token_required') else ''}"
        )
    else:
        print(f"web:    {web.get('state', 'off')}{' - ' + web['error'] if web.get('error') else ''}")
    voice = reply.get("voice") or {}
    retry = f" (text only; next try in {voice['retry_in_s']:.0f} s)" if voice.get("retry_in_s") is not None else ""
    print(f"voice:  {voice.get('input', 'none')}{' - ' + voice['error'] if voice.get('error') else ''}{retry}")
    for plugin in reply["plugins"]:
        mark = "ok" if plugin["loaded"] else f"FAILED: {plugin['error']}"
        print(f"plugin: {plugin['name']} ({mark})")
    return 0


def _stop(args: argparse.Namespace) -> int:
    _call(args, {"type": "stop"})
    print("stopped")
    return 0
