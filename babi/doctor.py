"""`babi doctor`: check each configured part and say what is wrong and how to fix it.

Each check returns one `Finding`: ok, or a problem with the exact fix (the package to
install, the group to join, the config key to set). Checks never raise: a check that
crashes is itself reported as a finding.
"""

from __future__ import annotations

import asyncio
import ctypes.util
import grp
import os
import shutil
import stat
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from babi.config import Config, socket_path
from babi.errors import BabiError


@dataclass(frozen=True, slots=True)
class Finding:
    part: str
    ok: bool
    detail: str
    fix: str = ""
    optional: bool = False
    """A problem that does not stop the configured setup (e.g. no microphone for text use)."""

    def line(self) -> str:
        mark = "ok  " if self.ok else ("warn" if self.optional else "FAIL")
        text = f"{mark} {self.part:10} {self.detail}"
        return f"{text}\n{'':16}fix: {self.fix}" if self.fix and not self.ok else text


def _user_groups() -> set[str]:
    names = set()
    for gid in os.getgroups():
        try:
            names.add(grp.getgrgid(gid).gr_name)
        except KeyError:
            continue
    return names


async def check_model(config: Config) -> Finding:
    from babi.voice.model import resolve_model_path

    try:
        path = resolve_model_path(config.voice.asr.model_path, config.voice.asr.lang)
    except BabiError as exc:
        return Finding("vosk model", False, str(exc).split(";")[0], str(exc).split("; ", 1)[-1], optional=True)
    return Finding("vosk model", True, f"{path}")


async def check_microphone(config: Config) -> Finding:
    from babi.voice.capture.microphone import import_sounddevice, input_devices

    try:
        sd = import_sounddevice()
    except BabiError as exc:
        return Finding("microphone", False, str(exc).split(";")[0], str(exc).split("; ", 1)[-1], optional=True)
    devices = input_devices(sd)
    if not devices:
        groups = _user_groups()
        fix = "plug in a microphone (USB or the dock's)" + (
            ""
            if "audio" in groups or os.getuid() == 0
            else "; add the user to the 'audio' group (sudo usermod -aG audio $USER)"
        )
        return Finding("microphone", False, "no capture device found", fix, optional=True)
    return Finding("microphone", True, f"{len(devices)} capture device(s): {devices[0]}")


async def check_speech(config: Config) -> Finding:
    engine = config.speech.engine
    if engine == "null":
        return Finding("speech", True, 'text only (speech.engine = "null")')
    espeak_lib = ctypes.util.find_library("espeak-ng") or ctypes.util.find_library("espeak")
    if engine == "pyttsx3" and espeak_lib is None:
        return Finding(
            "speech",
            False,
            "pyttsx3 needs the espeak-ng library; babi will run text only",
            'sudo apt install espeak-ng (or set speech.engine = "null")',
        )
    if engine == "wavfile" and shutil.which("espeak-ng") is None:
        return Finding(
            "speech", False, 'speech.engine = "wavfile" needs the espeak-ng program', "sudo apt install espeak-ng"
        )
    player = config.audio.command[0] if config.audio.command else ""
    if config.audio.player == "aplay" and shutil.which(player) is None:
        return Finding(
            "speech",
            False,
            f"{engine} ok, but {player!r} (plays speech and songs) is missing",
            'sudo apt install alsa-utils (or set audio.player = "null")',
        )
    if config.audio.player == "aplay" and not Path("/dev/snd").is_dir():
        return Finding(
            "speech",
            False,
            f"{engine} ok, but there is no sound card (/dev/snd)",
            'connect a speaker or USB sound card; set audio.player = "null" on a silent host',
            optional=True,
        )
    return Finding("speech", True, f"{engine} ({espeak_lib or 'espeak-ng'})")


async def check_transport(config: Config, port: str | None = None) -> Finding:
    kind = "serial" if port else config.transport.kind
    if kind == "emulator":
        return Finding("body", True, 'the built-in emulator (transport.kind = "emulator")')
    if kind == "serial":
        path = port or config.transport.serial.port
        if not path:
            return Finding(
                "body",
                False,
                'transport.kind is "serial" but no port is set',
                "set transport.serial.port (e.g. /dev/ttyUSB0) or pass --port",
            )
        p = Path(path)
        if not p.exists():
            return Finding(
                "body",
                False,
                f"serial port {path} does not exist",
                "plug in the adapter; `ls /dev/serial/by-id/` lists them; see docs/serial.md for a stable udev name",
            )
        if not os.access(p, os.R_OK | os.W_OK):
            st = p.stat()
            try:
                group = grp.getgrgid(st.st_gid).gr_name
            except KeyError:
                group = str(st.st_gid)
            return Finding(
                "body",
                False,
                f"no permission to use {path} (group {group}, mode {stat.filemode(st.st_mode)})",
                f"sudo usermod -aG {group} $USER, then log in again",
            )
        from babi.config import SerialConfig
        from babi.transport.serial import SerialTransport

        transport = SerialTransport(
            SerialConfig(port=path, baudrate=config.transport.serial.baudrate, open_timeout_s=3)
        )
        try:
            await transport.open()
        except BabiError as exc:
            return Finding("body", False, str(exc), "check the cable and the port name")
        finally:
            await transport.close()
        return Finding("body", True, f"serial {path} opens at {config.transport.serial.baudrate} baud")
    if kind == "ble":
        from bleak import BleakScanner

        from babi.transport.ble import bluetooth_error

        ble = config.transport.ble
        scanner_args: dict[str, Any] = dict(ble.bluez_args())
        try:
            async with asyncio.timeout(10):
                scanner = BleakScanner(**scanner_args)
                await scanner.start()
                await scanner.stop()
        except Exception as exc:
            error = bluetooth_error(exc, doing="scan")
            message = str(error)
            return Finding("body", False, message.split("; ", 1)[0], message.split("; ", 1)[-1])
        return Finding("body", True, f"Bluetooth works; the body is {ble.target} (run `babi scan` to see it)")
    raise AssertionError(f"unknown transport.kind {kind!r}")  # the config allows only the kinds above


async def check_chat(config: Config) -> Finding:
    chat = config.chat
    if chat.backend == "builtin":
        return Finding("chat", True, "built-in offline responder")
    if chat.backend not in ("openai", "ollama"):
        return Finding(
            "chat", True, f"chat.backend = {chat.backend!r} comes from a plugin; not checked here", optional=True
        )
    if not chat.base_url:
        return Finding(
            "chat",
            False,
            f"chat.backend = {chat.backend!r} needs chat.base_url",
            'set chat.base_url, e.g. "http://127.0.0.1:11434" for a local Ollama',
        )
    headers = {}
    if chat.backend == "openai" and chat.api_key_env:
        key = os.environ.get(chat.api_key_env)
        if not key:
            return Finding(
                "chat",
                False,
                f"the environment variable {chat.api_key_env} (chat.api_key_env) is not set",
                f"export {chat.api_key_env}=... (systemd: EnvironmentFile=/etc/babi/secrets.env)",
            )
        headers["Authorization"] = f"Bearer {key}"
    url = chat.base_url.rstrip("/") + ("/api/tags" if chat.backend == "ollama" else "/v1/models")
    try:
        async with httpx.AsyncClient(timeout=chat.timeout_s) as client:
            response = await client.get(url, headers=headers)
    except httpx.HTTPError as exc:
        return Finding(
            "chat",
            False,
            f"cannot reach {url}: {type(exc).__name__}: {exc}; the built-in responder will answer",
            "start the server, or fix chat.base_url",
            optional=True,
        )
    if response.status_code in (401, 403):
        return Finding(
            "chat",
            False,
            f"{url} refused the API key (HTTP {response.status_code})",
            f"check the key in ${chat.api_key_env or 'the variable named by chat.api_key_env'}",
        )
    if response.status_code >= 400:
        return Finding(
            "chat", False, f"{url} answered HTTP {response.status_code}", "check chat.base_url", optional=True
        )
    return Finding("chat", True, f"{chat.backend} at {chat.base_url} answers")


async def check_daemon(config: Config, socket: str | None = None) -> Finding:
    from babi.client import DaemonNotRunningError, request

    path = socket_path(config, socket, client=True)
    try:
        reply = await request(path, {"type": "status"}, timeout=3)
    except DaemonNotRunningError:
        return Finding(
            "daemon", False, f"not running on {path}", "babi run (or sudo systemctl start babi)", optional=True
        )
    except BabiError as exc:
        return Finding("daemon", False, str(exc), "", optional=True)
    link = reply.get("body", {}).get("link", {})
    return Finding(
        "daemon", True, f"running (pid {reply.get('pid')}), body {link.get('transport')} {link.get('state')}"
    )


async def check_integrations(config: Config) -> Finding:
    """The Wyoming services and the MQTT broker that config names, if any, answer."""
    services = []
    if config.voice.asr.backend == "wyoming":
        services.append(("voice.asr.uri", config.voice.asr.uri, "asr"))
    if config.speech.engine == "wyoming":
        services.append(("speech.uri", config.speech.uri, "tts"))
    if config.voice.wake.enabled and config.voice.wake.engine == "wyoming":
        services.append(("voice.wake.uri", config.voice.wake.uri, "wake"))
    if not services and not config.mqtt.enabled:
        return Finding("services", True, "no MQTT broker or Wyoming service configured (docs/integrations.md)")
    from babi.errors import ServiceError
    from babi.wyoming.asr_client import describe

    ok = []
    for key, uri, kind in services:
        try:
            info = await describe(uri, 3.0)
        except ServiceError as exc:
            return Finding("services", False, f"{key}: {exc}", f"start the service, or fix {key}", optional=True)
        if not getattr(info, kind):
            return Finding("services", False, f"{key}: {uri} offers no {kind}", f"point {key} at a {kind} service")
        ok.append(f"{kind} {getattr(info, kind)[0].name}")
    if config.mqtt.enabled:
        try:
            async with asyncio.timeout(3.0):
                _, writer = await asyncio.open_connection(config.mqtt.host, config.mqtt.port)
            writer.close()
        except (OSError, TimeoutError) as exc:
            return Finding(
                "services",
                False,
                f"MQTT broker {config.mqtt.host}:{config.mqtt.port} unreachable: {exc}",
                "start the broker, or fix mqtt.host / mqtt.port (babi runs on and retries)",
                optional=True,
            )
        ok.append(f"MQTT broker {config.mqtt.host}:{config.mqtt.port}")
    return Finding("services", True, ", ".join(ok))


CHECKS: list[Callable[..., Awaitable[Finding]]] = [
    check_model,
    check_microphone,
    check_speech,
    check_transport,
    check_chat,
    check_integrations,
    check_daemon,
]


async def run_checks(config: Config, *, port: str | None = None, socket: str | None = None) -> list[Finding]:
    findings = []
    for check in CHECKS:
        try:
            if check is check_transport:
                finding = await check(config, port)
            elif check is check_daemon:
                finding = await check(config, socket)
            else:
                finding = await check(config)
        except Exception as exc:
            finding = Finding(check.__name__.removeprefix("check_"), False, f"the check itself failed: {exc!r}")
        findings.append(finding)
    return findings
