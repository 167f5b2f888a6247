"""The babi daemon: one event loop that hears, understands, answers and moves the body.

`Daemon` is the composition root. It builds each part from config (plugins, motion library,
commands, transport, body, speech, chat, the control socket), starts them in dependency
order and stops them in reverse, so that whatever ends the process - SIGTERM, SIGINT, a
fatal error - the motors are stopped, speech is cut and the socket file is removed.
"""

from __future__ import annotations

import asyncio
import contextlib
import grp
import logging
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import httpx

from babi import __version__
from babi.body import Body, backoff, scheduler_config
from babi.chat.backend import ChatBackend
from babi.chat.registry import create_backend
from babi.config import Config, socket_path, state_dir
from babi.control import ControlError, ControlServer, Handler, optional_bool, optional_str, require_str
from babi.errors import BabiError, ConfigError
from babi.events import EventBus
from babi.intents import DEFAULT_COMMANDS, command_phrases, commands_from_config, merge_commands
from babi.languages import MultilingualMatcher
from babi.motions import MotionLibrary
from babi.notify import SystemdNotifier
from babi.pipeline import BODY_NOT_CONNECTED, ChatStage, FaceStage, IntentStage, Replier, SpeechStage
from babi.pipeline.announce import Announcer, SkillHost
from babi.pipeline.followup import FollowUps
from babi.plugins import PluginManager
from babi.speech.engines import create_player, create_speaker, start_speaker
from babi.speech.player import AudioPlayer, report_missing_players
from babi.speech.speaker import Speaker
from babi.tasks import TaskSupervisor
from babi.transport import Transport

if TYPE_CHECKING:
    from aiohttp import web

    from babi.mqtt.bridge import MqttBridge
    from babi.voice.input import Ears, VoiceInput
    from babi.web.server import WebServer

log = logging.getLogger(__name__)

TERMINATING_SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name)
    for name in ("SIGTERM", "SIGINT", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2", "SIGXCPU", "SIGXFSZ", "SIGPWR")
    if hasattr(signal, name)
)
"""Signals sent to end a process (by a user, a terminal, systemd, a resource limit) that it
can catch. Timer and I/O signals (SIGALRM, SIGVTALRM, SIGPROF, SIGIO) are left to whatever
runtime uses them: the GHC runtime of a date-parsing plugin ticks with SIGVTALRM."""


class Daemon:
    def __init__(
        self,
        config: Config,
        *,
        socket: Path | None = None,
        transport: Transport | None = None,
        speaker: Speaker | None = None,
        player: AudioPlayer | None = None,
        emulator_log: Path | None = None,
        notifier: SystemdNotifier | None = None,
    ) -> None:
        self.config = config
        self.socket_path = socket or socket_path(config)
        self.bus = EventBus()
        self.notifier = notifier or SystemdNotifier()
        self.plugins = PluginManager()
        self._transport_override = transport
        self._speaker_override = speaker
        self._player_override = player
        self._emulator_log = emulator_log
        self.tasks = TaskSupervisor(on_failure=self._task_failed)
        self.skill_tasks = TaskSupervisor()
        """Tasks skills spawn (`SkillHost.spawn`): logged when they fail, never fatal."""
        self.exit_code = 0
        """What `babi run` exits with: 1 when a long-lived task died, 128 + N after signal N."""
        self.signal: signal.Signals | None = None
        self._closers: list[Callable[[], Any]] = []
        self.started_at = time.time()
        self.body: Body | None = None
        self.speech: SpeechStage | None = None
        self.intents: IntentStage | None = None
        self.chat_backend: ChatBackend | None = None
        self.control: ControlServer | None = None
        self.face: FaceStage | None = None
        self.voice: VoiceInput | None = None
        self.mqtt: MqttBridge | None = None
        self.ears: Ears | None = None
        self.web: WebServer | None = None
        self.command_phrases: list[str] = []
        self.announcer: Announcer | None = None
        self.followups = FollowUps(on_timeout_text=self._announce_soon)
        self.skills: list[Any] = []

    # --- lifecycle --------------------------------------------------------------------

    async def start(self) -> None:
        try:
            await self._start()
        except BaseException:
            await self.close()
            raise

    async def _start(self) -> None:
        config = self.config
        # The socket first: a second daemon must stop here, before it opens the body.
        self.control = ControlServer(
            self.socket_path,
            self.handlers(),
            group=self._socket_group(),
            max_connections=config.daemon.max_connections,
            idle_timeout_s=config.daemon.idle_timeout_s,
            spawn=self.tasks.spawn_owned,
        )
        await self.control.claim()
        self.plugins.load_all(self._plugin_dirs(), settings=config.plugins, disabled=config.daemon.disabled_plugins)
        motions = self._motions()
        if config.face.enabled:
            self.face = FaceStage(config.face, self.bus)
            with self._blame("face.neutral"):
                self.face.load(motions)
        self.matcher = matcher = self._matcher(motions)
        with self._blame("chat.backend"):
            chat_backend = self._chat_backend()
        speaker = self._speaker_override or await start_speaker(create_speaker(config.speech))
        self._closers.append(speaker.stop)
        with self._blame("emulator.log" if config.transport.kind == "emulator" else "transport.kind"):
            transport = self._transport_override or self._make_transport()
        player = self._player_override or create_player(config.audio)
        report_missing_players([getattr(speaker, "player", None), player])
        self.body = Body(
            transport,
            motions,
            self.bus,
            player=player,
            scheduler_config=scheduler_config(config),
            backoff=backoff(config),
            spawn=self.tasks.spawn_owned,
        )
        await self.body.start()
        self._closers.append(self.body.close)
        self.speech = SpeechStage(speaker, self.bus)
        self._closers.append(self.speech.interrupt)
        replier = Replier(self.speech, self.bus)
        chat = ChatStage(
            chat_backend,
            replier,
            self.body,
            skills=self.plugins.registry.skills,
            emotions=self.face,
            history_turns=config.chat.history_turns,
            maxsize=max(1, config.daemon.max_pending // 2),
            followups=self.followups,
        )
        self.intents = IntentStage(
            matcher,
            motions,
            self.body,
            self.speech,
            chat,
            replier,
            self.bus,
            maxsize=config.daemon.max_pending,
            answer_timeout_s=config.daemon.request_timeout_s,
        )
        self.tasks.spawn(self.speech.run(), "speech")
        self.tasks.spawn(chat.run(), "chat")
        self.tasks.spawn(self.intents.run(), "intents")
        if self.face is not None:
            self.tasks.spawn(self.face.run(), "face")
        self.announcer = Announcer(self.speech, self.bus, self.body, self.body.posture)
        await self._start_skills(chat)
        self.command_phrases = list(command_phrases(matcher.commands, config.voice.asr.lang))
        from babi.voice.input import Ears

        self.ears = Ears(config.voice, self.intents, self.bus, self.command_phrases)
        if config.voice.input == "mic":
            from babi.voice.input import VoiceInput

            self.voice = VoiceInput(
                config.voice,
                self.intents,
                self.bus,
                commands=self.matcher,
                is_speaking=self._is_speaking,
                ears=self.ears,
            )
            self.tasks.spawn(self.voice.run(), "voice")

        await self.control.start()
        if config.mqtt.enabled:
            self._start_mqtt(matcher)
        if config.web.enabled:
            self.web = self._web_server(transport, matcher)
            await self.web.start()
        await self.notifier.ready(status=f"listening on {self.socket_path}")
        log.info(
            "babi %s ready: socket %s, body %s, speech %s, chat %s",
            __version__,
            self.socket_path,
            transport.name,
            getattr(speaker, "name", "?"),
            getattr(self.chat_backend, "name", "?"),
        )

    async def _start_skills(self, chat: ChatStage) -> None:
        """Give skills that act on their own (``start(host)``) their host; one that fails
        to start is dropped, logged and shown in `babi status`, and the daemon runs on."""
        assert self.announcer is not None
        directory = state_dir(self.config)
        host = SkillHost(self.announcer, directory, tuple(self.config.daemon.languages), self.skill_tasks.spawn)
        for skill in list(chat.skills):
            start = getattr(skill, "start", None)
            if start is None:
                continue
            name = getattr(skill, "name", repr(skill))
            try:
                await start(host)
            except asyncio.CancelledError:
                raise
            except Exception as exc:
                log.error("skill %s failed to start and is disabled: %s: %s", name, type(exc).__name__, exc)
                chat.skills.remove(skill)
                self.plugins.skill_failed(skill, f"{type(exc).__name__}: {exc}")
                continue
            stop = getattr(skill, "stop", None)
            if stop is not None:
                self._closers.append(stop)
        self.skills = chat.skills

    def _announce_soon(self, text: str, language: str) -> None:
        if self.announcer is not None:
            self.skill_tasks.spawn(self.announcer.announce(text, language=language, motion=None), "announce")

    def handlers(self) -> dict[str, Handler]:
        """The daemon's requests by type; the control socket (and any other front door) serves these."""
        return {
            "say": self._on_say,
            "stop": self._on_stop,
            "status": self._on_status,
            "motion": self._on_motion,
            "listen": self._on_listen,
            "face": self._on_face,
        }

    def _start_mqtt(self, matcher: MultilingualMatcher) -> None:
        """The broker as one more front door, to the same handlers as the socket."""
        from babi.mqtt.bridge import MqttBridge, command_buttons
        from babi.mqtt.config import read_password, tls_context
        from babi.mqtt.discovery import DeviceInfo, Topics

        assert self.body is not None
        config = self.config.mqtt
        device = DeviceInfo(
            Topics(config.topic_prefix, config.node),
            __version__,
            motions=sorted(self.body.motions),
            commands=command_buttons(matcher, self.config.daemon.language),
            emotions=sorted(self.face.designs) if self.face else (),
        )
        self.mqtt = MqttBridge(
            config,
            self.handlers(),
            self.bus,
            device,
            password=read_password(config, base_dir=self.config.base_dir),
            tls=tls_context(config, base_dir=self.config.base_dir),
        )
        self.mqtt.start()
        self._closers.append(self.mqtt.stop)
        self.tasks.spawn(self.mqtt.run(), "mqtt")

    def _plugin_dirs(self) -> list[Path]:
        """The config's plugin directories (relative to the config file); each must exist."""
        dirs = []
        for name in self.config.daemon.plugin_dirs:
            path = self.config.resolve(name)
            if not path.is_dir():
                raise self.config.error("daemon.plugin_dirs", f"{name!r} is not a directory ({path})")
            dirs.append(path)
        return dirs

    def _motions(self) -> MotionLibrary:
        """Built-in motions < plugins' < config's files (< designed emotions, added by the face)."""
        motions = MotionLibrary.builtin()
        self.plugins.add_motions_to(motions)
        for name in self.config.motion.files:
            path = self.config.resolve(name)
            if not path.is_file():
                raise self.config.error("motion.files", f"{name!r} is not a file ({path})")
            with self._blame("motion.files"):
                motions.load_file(path)
        return motions

    @contextlib.contextmanager
    def _blame(self, key: str) -> Iterator[None]:
        """An error building a part from config, as a `ConfigError` that names `key` with file
        and line (unless it names a key already)."""
        try:
            yield
        except ConfigError as exc:
            if exc.key is not None and str(exc).startswith(f"{self.config.source}:"):
                raise
            raise self.config.error(exc.key or key, str(exc)) from None
        except BabiError as exc:
            raise self.config.error(key, str(exc)) from None

    def _matcher(self, motions: MotionLibrary) -> MultilingualMatcher:
        """Built-in < plugins' < config's commands, each checked to play a motion that exists
        before anything moves."""
        config = self.config
        commands = merge_commands(
            DEFAULT_COMMANDS,
            self.plugins.registry.commands,
            commands_from_config(config.commands, source=config.source, locate=config.where),
        )
        for command in commands:
            if command.motion is not None:
                try:
                    motions[command.motion]
                except BabiError as exc:
                    if command.name in config.commands:
                        raise config.error(f"commands.{command.name}.motion", str(exc)) from None
                    raise ConfigError(f"command {command.name!r} plays an unknown motion: {exc}") from None
        return MultilingualMatcher(commands, config.daemon.languages)

    def _chat_backend(self) -> ChatBackend:
        http = httpx.AsyncClient(timeout=self.config.chat.timeout_s)
        self._closers.append(http.aclose)
        self.chat_backend = backend = create_backend(self.config.chat, http)
        self._closers.append(backend.aclose)
        return backend

    async def close(self) -> None:
        """No new requests, then the stages, then the parts in reverse order of start (the
        body's close leaves the motors at 00000+); every step runs even if one failed."""
        await self.notifier.stopping()
        if self.control is not None:
            await self.control.close()
        if self.web is not None:
            await self.web.close()
        await self.tasks.close()
        await self.skill_tasks.close()
        await self.followups.close()
        for closer in reversed(self._closers):
            try:
                await closer()
            except Exception:
                log.exception("error while shutting down %s", closer)
        self._closers.clear()

    async def run(self) -> None:
        """Start, serve until a terminating signal (or `request_shutdown`), then close.

        Every signal that would end the process and can be caught (`TERMINATING_SIGNALS`:
        closing the terminal sends SIGHUP, Ctrl-\\ SIGQUIT) ends it the same way, with the
        motors stopped, speech cut and the socket removed; the handlers stay in place until
        the close is done, so a second signal cannot cut it short. The exit code is then
        128 + the signal's number, as a shell reports a process that a signal ended."""
        loop = asyncio.get_running_loop()
        shutdown = asyncio.Event()
        self._shutdown = shutdown
        previous = self._catch_signals(loop)
        started = False
        try:
            await self.start()
            started = True
            # Again: a runtime that a plugin started may have taken them over (the GHC runtime
            # behind Duckling installs its own SIGINT and SIGQUIT handlers when it starts).
            self._catch_signals(loop)
            await shutdown.wait()
            if self.signal is None:
                log.info("shutting down")
        finally:
            try:
                await self.close()
                if started:
                    log.info("babi stopped")
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)

    def _catch_signals(self, loop: asyncio.AbstractEventLoop) -> dict[signal.Signals, Any]:
        """Plain `signal.signal` handlers that hand the signal to the loop, not asyncio's
        `add_signal_handler`: that one passes signals through the loop's self-pipe, and when a
        flood of thread wake-ups has filled the pipe the signal byte is dropped and SIGTERM is
        lost (seen with a capture device that delivers faster than real time). A Python
        handler runs whatever the pipe holds; the callback it queues is run by the loop."""

        def handler(signum: int, frame: object) -> None:
            loop.call_soon_threadsafe(self._on_signal, signal.Signals(signum))

        return {sig: signal.signal(sig, handler) for sig in TERMINATING_SIGNALS}

    def request_shutdown(self) -> None:
        shutdown = getattr(self, "_shutdown", None)
        if shutdown is not None:
            shutdown.set()

    def _on_signal(self, sig: signal.Signals) -> None:
        name = signal.Signals(sig).name
        if self.signal is not None:
            log.warning("%s: already shutting down (after %s)", name, signal.Signals(self.signal).name)
            return
        self.signal = sig
        log.info("%s: shutting down", name)
        if self.exit_code == 0:
            self.exit_code = 128 + int(sig)
        self.request_shutdown()

    def _socket_group(self) -> str:
        group = self.config.daemon.socket_group
        if group:
            try:
                grp.getgrnam(group)
            except KeyError:
                raise self.config.error(
                    "daemon.socket_group", f"there is no group {group!r} on this host (see /etc/group)"
                ) from None
        return group

    def _task_failed(self, name: str, exc: BaseException) -> None:
        log.critical("shutting down after %s died, so that systemd can restart babi", name)
        self.exit_code = 1
        self.request_shutdown()

    def _make_transport(self) -> Transport:
        config = self.config
        kind = config.transport.kind
        factory = self.plugins.registry.transports.get(kind)
        if factory is not None:
            made: Transport = factory(config)
            return made
        if kind == "serial":
            from babi.transport.serial import SerialTransport

            return SerialTransport(config.transport.serial)
        if kind == "ble":
            from babi.events import ChipNotification
            from babi.transport.ble.transport import BleTransport

            ble = BleTransport(config.transport.ble)
            ble.set_notification_callback(
                lambda data: self.bus.publish(
                    ChipNotification(t=asyncio.get_running_loop().time(), transport=ble.name, data=bytes(data))
                )
            )
            return ble
        from babi.transport.emulator import EmulatorTransport
        from firmware_emulator.emulator import TRAIL_HZ, Emulator
        from firmware_emulator.framelog import FrameLog

        log_path = self._emulator_log or (config.resolve(config.emulator.log) if config.emulator.log else None)
        frame_log = FrameLog(log_path) if log_path else None
        if frame_log is not None:
            self._closers.insert(0, _sync_closer(frame_log.close))
        # The daemon's body keeps a minute of trajectory (a status page's trail) and its last
        # thousand frames, not hours of them: the frame log is the full record.
        return EmulatorTransport(
            Emulator(
                watchdog_s=config.emulator.watchdog_s, log=frame_log, trail_max=int(60 * TRAIL_HZ), frames_max=1000
            )
        )

    def _web_server(self, transport: Transport, matcher: MultilingualMatcher) -> WebServer:
        from babi.web.access import token_path
        from babi.web.body_view import body_view
        from babi.web.server import CommandButton, WebServer

        assert self.body is not None
        config = self.config
        language = config.daemon.language
        buttons = [
            CommandButton(c.name, c.phrases[language][0], c.motion) for c in matcher.commands if c.phrases.get(language)
        ]
        return WebServer(
            config.web,
            self.bus,
            self.handlers(),
            body=body_view(transport, self.bus, watchdog_s=config.emulator.watchdog_s),
            face=self.face,
            commands=buttons,
            motions=sorted(self.body.motions),
            token_path=token_path(config),
            version=__version__,
            studio=self.studio_app(),
            spawn=self.tasks.spawn,
        )

    def _is_speaking(self) -> bool:
        return self.speech is not None and self.speech.speaking is not None

    async def _on_listen(self, request: dict[str, Any]) -> dict[str, Any]:
        """Hear a WAV file on the daemon's host. The path is checked first, on a thread: a bad
        one neither loads the speech model nor stalls the loop."""
        from babi.voice.capture.wav import probe_wav
        from babi.voice.input import listen_file

        assert self.intents is not None
        path = Path(require_str(request, "path", max_len=4096))
        if not path.is_absolute():
            raise ControlError(f"'path' must be absolute (the daemon's working directory is not yours): {path}")
        realtime = optional_bool(request, "realtime", True)
        await asyncio.to_thread(probe_wav, path)
        records, dropped = await listen_file(
            path,
            self.config.voice,
            self.intents,
            self.bus,
            commands=self.matcher,
            realtime=realtime,
            is_speaking=self._is_speaking,
            ears=self.ears,
        )
        return {"utterances": records, "dropped": dropped}

    def _skill_status(self) -> dict[str, Any]:
        found = {}
        for skill in self.skills:
            status = _skill_status_of(skill)
            if status is not None:
                found[str(getattr(skill, "name", skill))] = status
        return found

    def studio_app(self) -> web.Application:
        """The design studio (thesis Fig. 48, `babi.design.studio`) on this daemon's body and face,
        for the web server to mount at ``/design/``: candidates play on the daemon's body (only
        when it is open), and a saved design shows and plays at once."""
        from babi.design.store import DesignStore
        from babi.design.studio import create_studio_app

        if self.body is None:
            raise BabiError("the daemon has not started: no body for the design studio")
        face = self.face
        return create_studio_app(
            store=face.store if face is not None else DesignStore(self.config.face.designs_dir or None),
            body=self.body,
            work_dir=state_dir(self.config) / "design",
            on_saved=face.design_saved if face is not None else None,
        )

    # --- control requests -------------------------------------------------------------

    async def _on_say(self, request: dict[str, Any]) -> dict[str, Any]:
        assert self.intents is not None
        text = require_str(request, "text")
        utterance = self.intents.submit(text, source=optional_str(request, "source", "socket", max_len=64))
        try:
            async with asyncio.timeout(self.config.daemon.request_timeout_s):
                reply = await asyncio.shield(utterance.reply)
        except TimeoutError:
            raise BabiError(f"no answer within {self.config.daemon.request_timeout_s:g} s") from None
        return reply.as_dict()

    async def _on_stop(self, request: dict[str, Any]) -> dict[str, Any]:
        assert self.intents is not None
        await self.intents.stop()
        return {"stopped": True}

    async def _on_motion(self, request: dict[str, Any]) -> dict[str, Any]:
        assert self.body is not None
        name = require_str(request, "name", max_len=200)
        motion = self.body.motions[name]
        if not self.body.body_connected:
            raise BabiError(BODY_NOT_CONNECTED["en"])
        await self.body.play_motion(motion.name)
        return {"motion": motion.name, "duration_ms": motion.duration_ms}

    async def _on_face(self, request: dict[str, Any]) -> dict[str, Any]:
        emotion = require_str(request, "emotion", max_len=200)
        if self.face is None:
            raise BabiError("the face is off (face.enabled = false)")
        await self.face.show(emotion)
        return {"emotion": emotion}

    async def _on_status(self, request: dict[str, Any]) -> dict[str, Any]:
        assert self.body is not None and self.speech is not None and self.intents is not None
        return {
            "version": __version__,
            "pid": os.getpid(),
            "uptime_s": round(time.time() - self.started_at, 3),
            "socket": str(self.socket_path),
            "language": self.config.daemon.language,
            "languages": list(self.config.daemon.languages),
            "body": self.body.status(),
            "speech": {"engine": getattr(self.speech.speaker, "name", "?"), "speaking": self.speech.speaking},
            "chat": {"backend": getattr(self.chat_backend, "name", "?")},
            "face": self.face.status() if self.face else None,
            "voice": self.voice.status()
            if self.voice
            else {"input": "none", **(self.ears.status() if self.ears else {})},
            "pending": {"utterances": self.intents.queue.qsize(), "chat": self.intents.chat.queue.qsize()},
            "web": self.web.status() if self.web else {"state": "disabled", "url": None},
            "plugins": self.plugins.status(),
            "skills": self._skill_status(),
            "followup": self.followups.status(),
            "mqtt": self.mqtt.status() if self.mqtt else None,
            "motions": sorted(self.body.motions),
        }


def _skill_status_of(skill: Any) -> dict[str, Any] | None:
    status = getattr(skill, "status", None)
    if status is None:
        return None
    try:
        return dict(status())
    except Exception as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}


def _sync_closer(func: Callable[[], None]) -> Callable[[], Any]:
    async def close() -> None:
        func()

    return close
