"""`babi web url`: the address of the daemon's pages, with the access token when one is needed."""

from __future__ import annotations

import argparse
import contextlib
import socket
import sys
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

from babi.client import DaemonNotRunningError, request_sync
from babi.config import load_config, socket_path
from babi.errors import BabiError


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    web = subparsers.add_parser("web", help="the face page, control page and event stream in a browser")
    commands = web.add_subparsers(dest="web_command", metavar="COMMAND", required=True)
    url = commands.add_parser("url", help="print the URL of the pages (with the token when one is needed)")
    url.add_argument("--face", action="store_true", help="the face page (for the phone's screen)")
    url.add_argument("--config", type=Path, help="config file, for [web] and daemon.socket")
    url.add_argument("--socket", help="control socket path (default: $BABI_SOCKET, the runtime dir)")
    url.set_defaults(func=_url)


def _url(args: argparse.Namespace) -> int:
    from babi.web.access import is_loopback, load_or_create_token, token_path

    config = load_config(args.config)
    if not config.web.enabled:
        raise BabiError("the web server is off (web.enabled = false in the config)")
    base = f"http://{_host(config.web.host)}:{config.web.port}/"
    try:
        reply = request_sync(socket_path(config, args.socket), {"type": "status"}, timeout=5.0)
    except DaemonNotRunningError:
        print("babi: no daemon is running; this is the URL it will serve", file=sys.stderr)
    else:
        web = reply.get("web") or {}
        if web.get("url"):
            base = _reachable(str(web["url"]))
        else:
            print(f"babi: the daemon's web server is {web.get('state')}: {web.get('error')}", file=sys.stderr)
    url = base + ("face" if args.face else "")
    if not is_loopback(config.web.host):
        url += "?token=" + load_or_create_token(token_path(config))
    print(url)
    return 0


def _reachable(url: str) -> str:
    parts = urlsplit(url)
    return urlunsplit(parts._replace(netloc=f"{_host(parts.hostname or '')}:{parts.port}"))


def _host(host: str) -> str:
    """A bind-everything address becomes this host's own address, which a phone can open."""
    if host in ("0.0.0.0", "::", ""):
        host = _own_address(socket.AF_INET6 if host == "::" else socket.AF_INET)
    return f"[{host}]" if ":" in host else host


def _own_address(family: socket.AddressFamily) -> str:
    """The address of the interface that holds the default route; connecting a UDP socket
    sends nothing, it only asks the kernel for a route."""
    probe = ("192.0.2.1", 9) if family == socket.AF_INET else ("2001:db8::1", 9)
    with contextlib.suppress(OSError), socket.socket(family, socket.SOCK_DGRAM) as sock:
        sock.connect(probe)
        return str(sock.getsockname()[0])
    return socket.gethostname()
