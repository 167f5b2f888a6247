"""Running one of babi's Wyoming services until SIGTERM or SIGINT (`babi serve`)."""

from __future__ import annotations

import asyncio
import logging
import signal
from functools import partial
from typing import TextIO

from wyoming.server import AsyncServer, AsyncTcpServer, HandlerFactory

from babi.config import Config
from babi.errors import BabiError, ConfigError
from babi.intents import DEFAULT_COMMANDS, command_phrases, commands_from_config, merge_commands

log = logging.getLogger(__name__)

DEFAULT_URIS = {"asr": "tcp://127.0.0.1:10300", "tts": "tcp://127.0.0.1:10200", "wake": "tcp://127.0.0.1:10400"}


def server_for(uri: str) -> AsyncServer:
    try:
        return AsyncServer.from_uri(uri)
    except ValueError as exc:
        raise ConfigError(f"--uri {uri!r}: {exc}") from None


async def serve(service: str, config: Config, uri: str, *, out: TextIO, stop: asyncio.Event | None = None) -> None:
    factory, summary = await _factory(service, config)
    server = server_for(uri)
    try:
        await server.start(factory)
    except OSError as exc:
        raise BabiError(f"cannot listen on {uri}: {exc.strerror or exc}") from None
    if isinstance(server, AsyncTcpServer) and server.port == 0:
        uri = f"tcp://{server.host}:{_bound_port(server)}"
    print(f"babi serve {service}: listening on {uri} ({summary})", file=out, flush=True)
    stop = stop or asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    try:
        await stop.wait()
    finally:
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.remove_signal_handler(sig)
        await server.stop()


def _bound_port(server: AsyncTcpServer) -> int:
    inner = getattr(server, "_server", None)
    sockets = inner.sockets if inner is not None else ()
    return int(sockets[0].getsockname()[1]) if sockets else server.port


async def _factory(service: str, config: Config) -> tuple[HandlerFactory, str]:
    if service == "asr":
        from babi.voice.asr import load_model
        from babi.wyoming.asr_server import AsrHandler, AsrService, model_for
        from babi.wyoming.describe import asr_info

        asr = config.voice.asr
        model = model_for(asr)
        await asyncio.to_thread(load_model, model)
        commands = merge_commands(DEFAULT_COMMANDS, commands_from_config(config.commands, source=config.source))
        phrases = list(dict.fromkeys([*command_phrases(commands, config.daemon.language), *config.voice.stop_words]))
        service_state = AsrService(asr, phrases, asr_info(model, asr.lang))
        return partial(AsrHandler, service=service_state), f"vosk model {model.name}, {len(phrases)} command phrases"
    if service == "tts":
        from babi.wyoming.describe import espeak_voices, tts_info
        from babi.wyoming.tts_server import TtsHandler, TtsService

        voices = await espeak_voices()
        if not voices:
            raise BabiError("espeak-ng is not installed (apt install espeak-ng): nothing to speak with")
        default = config.speech.voice or "en"
        tts = TtsService(tts_info(voices), voices, default_voice=default, rate_wpm=config.speech.rate_wpm)
        return partial(TtsHandler, service=tts), f"espeak-ng, {len(voices)} voices, default {default}"
    raise ConfigError(f"unknown service {service!r} (asr or tts)")
