"""The MQTT bridge: the broker as one more way in, and the bus's state out to it.

A message on a command topic becomes the same request the control socket serves (say,
motion, stop, face) and goes to the daemon's own handler; its outcome is published on
``<prefix>/<node>/result``. State follows the event bus into a small snapshot (link,
motion, speaking, last utterance, last reply, face) that is published retained, only
what changed, and all of it again after every (re)connect and whenever Home Assistant
announces it restarted.

The broker is never needed for babi to run: the bridge's task reconnects with backoff
(aioesphomeapi's rule: auth failures wait the longest), logs one warning when the broker
goes and one line when it is back. The broker's last will marks the device unavailable
if babi dies; a clean stop says "offline" itself.
"""

from __future__ import annotations

import asyncio
import json
import logging
import random
import ssl
from collections import deque
from collections.abc import Awaitable, Callable, Mapping
from typing import Any, Protocol

import aiomqtt

from babi.config import MqttConfig
from babi.control import Handler, dispatch
from babi.errors import BabiError
from babi.events import (
    Event,
    EventBus,
    FaceChanged,
    LinkStateChanged,
    MotionAborted,
    MotionFinished,
    MotionStarted,
    ReplyReady,
    SpeakingFinished,
    SpeakingStarted,
    UtteranceHeard,
)
from babi.intents import Command, Intent
from babi.link import Backoff
from babi.mqtt.discovery import IDLE, MAX_STATE, OFF, ON, CommandButton, DeviceInfo, discovery_messages

log = logging.getLogger(__name__)

ClientFactory = Callable[..., aiomqtt.Client]

MAX_PENDING = 16
"""Requests from the broker being served at once; more get a "busy" result."""
_AUTH_CODES = {4, 5, 134, 135}
"""CONNACK codes for a bad user name or password / not authorised (MQTT 3.1.1 and 5)."""


class MqttBridge:
    """One daemon stage: `start` (follow the bus), `run` (the connection, forever), `stop`."""

    def __init__(
        self,
        config: MqttConfig,
        handlers: Mapping[str, Handler],
        bus: EventBus,
        device: DeviceInfo,
        *,
        password: str | None = None,
        tls: ssl.SSLContext | None = None,
        client_factory: ClientFactory = aiomqtt.Client,
        rng: random.Random | None = None,
    ) -> None:
        self.config = config
        self.handlers = handlers
        self.bus = bus
        self.device = device
        self.topics = device.topics
        self.password = password
        self.tls = tls
        self.client_factory = client_factory
        self.backoff = Backoff(initial_s=config.backoff_initial_s, max_s=config.backoff_max_s, jitter=0.2)
        self.rng = rng or random.Random()
        self.connected = False
        self.connects = 0
        self.attempts = 0
        self.last_error: str | None = None
        self._state: dict[str, str] = {}
        self._dirty: set[str] = set()
        self._changed = asyncio.Event()
        self._announce = False
        self._current: MotionStarted | None = None
        self._claims: deque[tuple[str, float]] = deque(maxlen=8)
        """(motion, loop time of the request) for motions that MQTT requests played."""
        self._requests: set[asyncio.Task[None]] = set()
        self._client: aiomqtt.Client | None = None
        self._unsubscribe: Callable[[], None] = lambda: None

    @property
    def broker(self) -> str:
        return f"{self.config.host}:{self.config.port}"

    # --- lifecycle --------------------------------------------------------------------

    def start(self) -> None:
        self._unsubscribe = self.bus.add_listener(
            self._on_event,
            LinkStateChanged,
            MotionStarted,
            MotionFinished,
            MotionAborted,
            SpeakingStarted,
            SpeakingFinished,
            UtteranceHeard,
            ReplyReady,
            FaceChanged,
        )

    async def stop(self) -> None:
        self._unsubscribe()
        for task in list(self._requests):
            task.cancel()
        if self._requests:
            await asyncio.wait(self._requests)

    async def run(self) -> None:
        while True:
            try:
                await self._session()
            except aiomqtt.MqttError as exc:
                await self._lost(exc)
            delay = self._next_delay()
            await asyncio.sleep(delay)

    def _next_delay(self) -> float:
        delay = self.backoff.delay(self.attempts, self.rng)
        self.attempts += 1
        return delay

    async def _lost(self, exc: aiomqtt.MqttError) -> None:
        was_connected, self.connected, self._client = self.connected, False, None
        reason = str(exc) or type(exc).__name__
        self.last_error = reason
        if isinstance(exc, aiomqtt.MqttCodeError) and _code(exc) in _AUTH_CODES:
            self.attempts = max(self.attempts, 30)
            log.error(
                "MQTT broker %s refused babi's login (%s): check mqtt.username and the password; retrying every %g s",
                self.broker,
                reason,
                self.config.backoff_max_s,
            )
        elif was_connected:
            log.warning("MQTT broker %s lost (%s); babi runs on and reconnects", self.broker, reason)
        elif self.attempts == 0:
            log.warning("MQTT broker %s unreachable (%s); babi runs on and keeps trying", self.broker, reason)
        else:
            log.debug("MQTT broker %s still unreachable: %s", self.broker, reason)
        if was_connected and self.config.stop_on_disconnect and self._playing_for_mqtt():
            log.warning("stopping motion started over MQTT: the broker that could stop it is gone")
            try:
                await self.handlers["stop"]({"type": "stop"})
            except BabiError as err:
                log.error("could not stop the motion: %s", err)

    # --- one connection ---------------------------------------------------------------

    async def _session(self) -> None:
        t = self.topics
        client = self.client_factory(
            self.config.host,
            self.config.port,
            username=self.config.username or None,
            password=self.password,
            identifier=f"babi-{t.node}",
            will=aiomqtt.Will(t.availability, "offline", qos=1, retain=True),
            keepalive=self.config.keepalive_s,
            tls_context=self.tls,
            timeout=10,
        )
        async with client:
            self._client = client
            self.connected = True
            self.connects += 1
            if self.attempts:
                log.info("MQTT broker %s connected after %d attempt(s)", self.broker, self.attempts + 1)
            else:
                log.info("MQTT broker %s connected as node %s", self.broker, t.node)
            self.attempts = 0
            self.last_error = None
            try:
                for topic in t.commands:
                    await client.subscribe(topic, qos=1)
                if self.config.discovery:
                    await client.subscribe(f"{self.config.discovery_prefix}/status", qos=1)
                await self._publish_all(client)
                await client.publish(t.availability, "online", qos=1, retain=True)
                await _first_failure(self._publish_changes(client), self._receive(client))
            except asyncio.CancelledError:
                # Shutting down: say goodbye, since a clean disconnect fires no last will.
                self.connected, self._client = False, None
                await _best_effort(client.publish(t.availability, "offline", qos=1, retain=True))
                raise

    async def _publish_all(self, client: aiomqtt.Client) -> None:
        if self.config.discovery:
            for topic, payload in discovery_messages(self.device, self.config.discovery_prefix):
                await client.publish(topic, json.dumps(payload), qos=1, retain=True)
        await self._snapshot()
        self._dirty.clear()
        for key, value in sorted(self._state.items()):
            await client.publish(self.topics.state(key), value, qos=1, retain=True)

    async def _snapshot(self) -> None:
        """Fresh state from the daemon's own status handler, for what the bus may not have
        said yet (the link came up before the bridge, the face's neutral design)."""
        try:
            status = await self.handlers["status"]({"type": "status"})
        except BabiError as exc:
            log.warning("status for MQTT failed: %s", exc)
            return
        body = status.get("body") or {}
        link = (body.get("link") or {}).get("state")
        if isinstance(link, str):
            self._state["link"] = link
        self._state["motion"] = body.get("motion") or IDLE
        self._state["speaking"] = ON if (status.get("speech") or {}).get("speaking") else OFF
        face = status.get("face") or {}
        if face.get("emotion"):
            self._state["face"] = face["emotion"]

    async def _publish_changes(self, client: aiomqtt.Client) -> None:
        while True:
            await self._changed.wait()
            self._changed.clear()
            if self._announce:
                self._announce = False
                await self._publish_all(client)
                continue
            dirty, self._dirty = self._dirty, set()
            for key in sorted(dirty):
                await client.publish(self.topics.state(key), self._state[key], qos=1, retain=True)

    async def _receive(self, client: aiomqtt.Client) -> None:
        commands = self.topics.commands
        ha_status = f"{self.config.discovery_prefix}/status"
        async for message in client.messages:
            topic = str(message.topic)
            payload = _text(message.payload)
            if topic == ha_status:
                if payload == "online":
                    log.info("Home Assistant (re)started; announcing babi again")
                    self._announce = True
                    self._changed.set()
                continue
            kind = commands.get(topic)
            if kind is None:
                continue
            if message.retain:
                log.warning("ignoring a retained message on %s: commands must not be retained", topic)
                continue
            if len(self._requests) >= MAX_PENDING:
                await self._result(kind, payload, {"ok": False, "error": "busy: too many requests over MQTT"})
                continue
            task = asyncio.create_task(self._serve(kind, payload), name=f"babi-mqtt-{kind}")
            self._requests.add(task)
            task.add_done_callback(self._requests.discard)

    # --- requests ---------------------------------------------------------------------

    async def _serve(self, kind: str, payload: str | None) -> None:
        if payload is None:
            await self._result(kind, None, {"ok": False, "error": f"{kind}: the payload is not UTF-8 text"})
            return
        request: dict[str, Any] = {"type": kind}
        if kind == "say":
            request.update(text=payload, source="mqtt")
        elif kind == "motion":
            request["name"] = payload.strip()
        elif kind == "face":
            request["emotion"] = payload.strip()
        t_request = asyncio.get_running_loop().time()
        reply = await dispatch(self.handlers, request)
        if reply["ok"] and isinstance(reply.get("motion"), str):
            self._claims.append((reply["motion"], t_request))
        if not reply["ok"]:
            log.warning("MQTT %s %r: %s", kind, payload[:80], reply["error"])
        await self._result(kind, payload, reply)

    async def _result(self, kind: str, payload: str | None, reply: dict[str, Any]) -> None:
        client = self._client
        if client is None or not self.connected:
            return
        body = {"request": kind, "payload": (payload or "")[:MAX_STATE], **reply}
        await _best_effort(client.publish(self.topics.result, json.dumps(body, ensure_ascii=False), qos=1))

    # --- state from the bus -----------------------------------------------------------

    def _on_event(self, event: Event) -> None:
        if isinstance(event, LinkStateChanged):
            self._set("link", event.state)
        elif isinstance(event, MotionStarted):
            self._current = event
            self._set("motion", event.motion)
        elif isinstance(event, (MotionFinished, MotionAborted)):
            if self._current is not None and event.run_id == self._current.run_id:
                self._current = None
                self._set("motion", IDLE)
        elif isinstance(event, SpeakingStarted):
            self._set("speaking", ON)
        elif isinstance(event, SpeakingFinished):
            self._set("speaking", OFF)
        elif isinstance(event, UtteranceHeard):
            self._set("heard", event.text)
        elif isinstance(event, ReplyReady):
            self._set("reply", event.text)
        elif isinstance(event, FaceChanged):
            self._set("face", event.emotion)

    def _playing_for_mqtt(self) -> bool:
        """The motion playing now is one an MQTT request asked for (the same motion,
        started after that request came in)."""
        current = self._current
        return current is not None and any(m == current.motion and t <= current.t for m, t in self._claims)

    def _set(self, key: str, value: str) -> None:
        value = value[:MAX_STATE]
        if self._state.get(key) == value:
            return
        self._state[key] = value
        self._dirty.add(key)
        self._changed.set()

    def status(self) -> dict[str, object]:
        return {
            "broker": self.broker,
            "node": self.topics.node,
            "connected": self.connected,
            "connects": self.connects,
            "last_error": self.last_error,
            "discovery": self.config.discovery_prefix if self.config.discovery else None,
        }


class Matcher(Protocol):
    """The daemon's intent matcher, one language or several."""

    commands: list[Command]

    def match(self, text: str) -> Intent: ...


def command_buttons(matcher: Matcher, language: str) -> list[CommandButton]:
    """A button per command, pressed by saying the first of its phrases that the daemon's
    own matcher hears as that command (so a button never runs another command than its
    label says); a command with no such phrase gets no button."""
    buttons = []
    for command in matcher.commands:
        phrases = command.phrases.get(language, ())
        phrase = next((p for p in phrases if getattr(matcher.match(p).command, "name", None) == command.name), None)
        if phrase is None:
            if phrases:
                log.warning("no MQTT button for command %s: each of its phrases is heard as another", command.name)
            continue
        buttons.append(CommandButton(command.name, phrase, stop=command.stop))
    return buttons


def _code(exc: aiomqtt.MqttCodeError) -> int | None:
    rc = exc.rc
    value = getattr(rc, "value", rc)
    return value if isinstance(value, int) else None


def _text(payload: Any) -> str | None:
    if isinstance(payload, (bytes, bytearray)):
        try:
            return bytes(payload).decode("utf-8")
        except UnicodeDecodeError:
            return None
    if payload is None:
        return ""
    return str(payload)


async def _best_effort(publish: Awaitable[None]) -> None:
    """A publish that may fail because the connection just went: not worth an error."""
    try:
        async with asyncio.timeout(2.0):
            await publish
    except (aiomqtt.MqttError, TimeoutError) as exc:
        log.debug("MQTT publish dropped: %s", exc)


async def _first_failure(*coros: Awaitable[None]) -> None:
    """Run `coros` together until one ends; cancel the others and re-raise its error."""
    tasks = [asyncio.ensure_future(c) for c in coros]
    try:
        done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.wait(tasks)
    for task in done:
        if not task.cancelled() and task.exception() is not None:
            raise task.exception()  # type: ignore[misc]
