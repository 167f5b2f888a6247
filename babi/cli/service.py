"""`babi service install [--user]`: the systemd service, as docs/systemd.md describes it."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("service", help="install babi as a systemd service")
    sub = parser.add_subparsers(dest="service_command", metavar="ACTION", required=True)
    install = sub.add_parser(
        "install",
        help="create the babi user (with the groups this host has), its state directory, "
        "/etc/babi/config.toml, the unit, and fetch the speech model as that user",
    )
    install.add_argument("--user", action="store_true", help="a systemctl --user unit that runs as you instead")
    install.add_argument("--root", type=Path, default=Path("/"), help="install under this directory (an image)")
    install.add_argument("--lang", default="en", help="speech model to fetch (default: en)")
    install.add_argument("--no-model", action="store_true", help="do not fetch a speech model")
    install.add_argument("--model-from", type=Path, help="copy this installed vosk model folder instead of downloading")
    install.set_defaults(func=_install)


def _install(args: argparse.Namespace) -> int:
    from babi import service

    model = None if args.no_model else args.lang
    if args.user:
        report = service.install_user(model=None if args.model_from else model)
    else:
        chat_url = ""
        config = service.System(args.root).path(service.CONFIG)
        if config.exists():
            from babi.config import load_config

            chat_url = load_config(config).chat.base_url
        report = service.install_system(
            service.System(args.root), model=model, model_from=args.model_from, chat_url=chat_url
        )
    for line in report.done:
        print(f"done: {line}")
    for line in report.next:
        print(f"next: {line}")
    return 0
