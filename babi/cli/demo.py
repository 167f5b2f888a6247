"""`babi demo`: the main job in one command, for a first run with no hardware.

It starts `babi run` against the built-in emulator on a private socket, says "open" to it
exactly as `babi say open` does, shows the reply and the emulated body opening, and stops
the daemon again.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from babi.client import request
from babi.errors import BabiError


def register(subparsers: argparse._SubParsersAction) -> None:
    demo = subparsers.add_parser("demo", help="run the daemon on the built-in emulator, say 'open', show the answer")
    demo.add_argument("utterances", nargs="*", default=["open"], help="what to say (default: open)")
    demo.add_argument("--config", type=Path, help="config file for the daemon")
    demo.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory(prefix="babi-demo-") as tmp:
        socket = Path(tmp) / "babi.sock"
        command = [sys.executable, "-m", "babi", "run", "--socket", str(socket)]
        if args.config:
            command += ["--config", str(args.config)]
        print(f"$ babi run --socket {socket}", flush=True)
        daemon = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, env=os.environ.copy())
        try:
            code = asyncio.run(_talk(socket, args.utterances, daemon))
        finally:
            daemon.send_signal(signal.SIGTERM)
            try:
                _, err = daemon.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                daemon.kill()
                _, err = daemon.communicate()
            for line in (err or "").splitlines():
                if "speech off" in line or "ERROR" in line or "CRITICAL" in line:
                    print(f"  daemon: {line}", file=sys.stderr)
        # The daemon answers SIGTERM with 128 + 15, as a service should: that is our own stop.
        if daemon.returncode in (0, 128 + signal.SIGTERM):
            print("daemon stopped")
            return code
        print(f"daemon stopped with exit {daemon.returncode}", file=sys.stderr)
        return code or 1


async def _talk(socket: Path, utterances: list[str], daemon: subprocess.Popen[str]) -> int:
    deadline = time.monotonic() + 30
    while True:
        if daemon.poll() is not None:
            raise BabiError(
                f"the daemon exited with {daemon.returncode}: {(daemon.stderr.read() if daemon.stderr else '').strip()}"
            )
        if socket.exists():
            status = await request(socket, {"type": "status"}, timeout=5)
            if status.get("ok") and status["body"]["link"]["state"] == "connected":
                break
        if time.monotonic() > deadline:
            raise BabiError("the daemon did not get ready within 30 s")
        await asyncio.sleep(0.1)
    print(
        f"daemon ready: body {status['body']['link']['transport']}, speech {status['speech']['engine']}, "
        f"chat {status['chat']['backend']}"
    )
    for text in utterances:
        print(f"$ babi say {text}")
        reply = await request(socket, {"type": "say", "text": text})
        if not reply.get("ok"):
            print(f"babi: {reply.get('error')}", file=sys.stderr)
            return 1
        print(reply["reply"] or f"({reply['command']})")
        if reply.get("motion"):
            motion = await _wait_motion(socket)
            body = motion["body"].get("emulator", {})
            print(
                f"  motion {reply['motion']} done: height {body.get('height_mm', 0):.0f} mm, "
                f"upper joint {body.get('upper_joint_deg', 0):.0f} deg, lower joint {body.get('lower_joint_deg', 0):.0f} deg, "
                f"at x={body.get('x_m', 0):.3f} m y={body.get('y_m', 0):.3f} m"
            )
    return 0


async def _wait_motion(socket: Path) -> dict:
    while True:
        status = await request(socket, {"type": "status"}, timeout=5)
        if status["body"]["motion"] is None:
            return status
        await asyncio.sleep(0.1)
