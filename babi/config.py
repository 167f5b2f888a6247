"""Typed configuration, loaded from TOML (`config.toml` at the repo root documents it all).

Every section is a dataclass whose defaults are the embedded defaults, so babi runs with no
file at all. The loader is strict: an unknown key, a wrong type or a bad value is a
`ConfigError` naming the key, the file and, where it can be found, the line. Secrets are
never in the file: config names the environment variable that holds them.
"""

from __future__ import annotations

import dataclasses
import enum
import os
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from babi.voice.asr import AsrConfig
from babi.chat.backend import ChatConfig
from babi.errors import ConfigError
from babi.speech.engines import AudioConfig, SpeechConfig
from babi.voice.vad import VadConfig


@dataclass(frozen=True)
class DaemonConfig:
    socket: str = ""
    """Control socket path; empty: $BABI_SOCKET, else $RUNTIME_DIRECTORY/babi.sock (systemd),
    else $XDG_RUNTIME_DIR/babi/babi.sock, else /tmp/babi-$UID/babi.sock."""
    socket_group: str = ""
    """Group that may use the socket (mode 0660); empty: owner only (0600)."""
    language: str = "en"
    """Language of the command list and replies: en or zh."""
    max_pending: int = 64
    """Utterances waiting to be handled; beyond this a request is refused as busy."""
    request_timeout_s: float = 30.0
    plugin_dirs: tuple[str, ...] = ("plugins",)
    """Directories of plugin modules (relative to the config file's directory)."""
    disabled_plugins: tuple[str, ...] = ()
    log_level: str = "info"

    def __post_init__(self) -> None:
        _one_of("daemon.language", self.language, ("en", "zh"))
        _positive("daemon.max_pending", self.max_pending)
        _positive("daemon.request_timeout_s", self.request_timeout_s)
        _one_of("daemon.log_level", self.log_level, ("debug", "info", "warning", "error"))


@dataclass(frozen=True)
class SerialSection:
    port: str = ""
    """e.g. /dev/ttyUSB0, /dev/rfcomm0, /dev/babi (udev symlink), or the emulator's pty."""
    baudrate: int = 9600

    def __post_init__(self) -> None:
        _positive("transport.serial.baudrate", self.baudrate)


@dataclass(frozen=True)
class BleSection:
    address: str = ""
    """The body's address (`babi scan` lists them); wins over `name`."""
    name: str = ""
    """Advertised name to look for when no address is set (an HM-10 says "HMSoft")."""
    module: Literal["hm10", "nus"] = "hm10"
    characteristic: str = ""
    """Write characteristic UUID; empty: the module's default (HM-10 FFE1, Nordic UART RX)."""
    notify_characteristic: str = ""
    write_with_response: bool = False
    scan_timeout_s: float = 10.0
    connect_timeout_s: float = 20.0
    write_timeout_s: float = 2.0
    """A write that hangs this long counts as a lost link."""
    adapter: str = ""
    """BlueZ adapter (hci1); empty: the default one."""

    def __post_init__(self) -> None:
        _one_of("transport.ble.module", self.module, ("hm10", "nus"))


@dataclass(frozen=True)
class LinkSection:
    backoff_initial_s: float = 0.5
    backoff_max_s: float = 30.0
    backoff_jitter: float = 0.2
    """Each wait is scaled by a random factor in [1 - jitter, 1 + jitter]."""

    def __post_init__(self) -> None:
        _positive("transport.link.backoff_initial_s", self.backoff_initial_s)
        _positive("transport.link.backoff_max_s", self.backoff_max_s)
        if not 0 <= self.backoff_jitter < 1:
            raise ConfigError(f"transport.link.backoff_jitter must be in [0, 1), got {self.backoff_jitter}")


@dataclass(frozen=True)
class TransportConfig:
    kind: Literal["emulator", "serial", "ble"] = "emulator"
    serial: SerialSection = field(default_factory=SerialSection)
    ble: BleSection = field(default_factory=BleSection)
    link: LinkSection = field(default_factory=LinkSection)

    def __post_init__(self) -> None:
        _one_of("transport.kind", self.kind, ("emulator", "serial", "ble"))


@dataclass(frozen=True)
class EmulatorConfig:
    watchdog_s: float = 2.0
    log: str = ""
    """Write the in-process emulator's frame log (JSON lines) here; empty: no log."""

    def __post_init__(self) -> None:
        if self.watchdog_s < 0:
            raise ConfigError(f"emulator.watchdog_s must be >= 0, got {self.watchdog_s}")


@dataclass(frozen=True)
class MotionConfig:
    keepalive_s: float = 1.0
    policy: Literal["preempt", "queue"] = "preempt"
    max_queue: int = 8
    files: tuple[str, ...] = ()
    """Extra motion files (TOML), relative to the config file; they override built-ins."""

    def __post_init__(self) -> None:
        if self.keepalive_s < 0:
            raise ConfigError(f"motion.keepalive_s must be >= 0, got {self.keepalive_s}")
        _one_of("motion.policy", self.policy, ("preempt", "queue"))
        _positive("motion.max_queue", self.max_queue)


@dataclass(frozen=True)
class FaceConfig:
    enabled: bool = True
    neutral: str = "pleasure"
    """Design shown when no answer carries an emotion."""
    play_motion: bool = False
    """After a chat answer with an emotion, play that design's motion if the body is idle.
    Off by default: chatting alone should never move the body."""
    output: str = ""
    """Write the current face (SVG) here for a screen to show; empty: nowhere."""
    designs_dir: str = ""
    """Design store; empty: $BABI_DESIGN_DIR or the user data dir (shipped designs as fallback)."""
    lexicon: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """face.lexicon.EMOTION = ["word", ...]: more words that make an answer carry EMOTION."""


@dataclass(frozen=True)
class VoiceConfig:
    input: Literal["none", "mic"] = "none"
    """"mic": the daemon listens to the microphone all the time; "none": text only (and
    `babi listen FILE` requests)."""
    device: str = ""
    """Microphone: a device name, part of one, or an index; empty: the system default."""
    half_duplex: bool = True
    """While BaBi speaks, ignore what the microphone hears except the stop words."""
    stop_words: tuple[str, ...] = ("stop",)
    noise_suppression: int = 4
    """WebRTC noise suppression before the VAD and the recognizer: 0 off, 1 (mild) .. 4."""
    auto_gain_dbfs: int = 0
    """WebRTC automatic gain towards this many dB below full scale: 0 off, 1 .. 31."""
    vad: VadConfig = field(default_factory=VadConfig)
    asr: AsrConfig = field(default_factory=AsrConfig)

    def __post_init__(self) -> None:
        self.cleanup  # checks the ranges, naming the key

    @property
    def cleanup(self) -> Any:
        """What `VoiceFrontEnd(cleanup=...)` takes."""
        from babi.voice.cleanup import CleanupConfig

        return CleanupConfig(self.noise_suppression, self.auto_gain_dbfs)


@dataclass(frozen=True)
class Config:
    daemon: DaemonConfig = field(default_factory=DaemonConfig)
    transport: TransportConfig = field(default_factory=TransportConfig)
    emulator: EmulatorConfig = field(default_factory=EmulatorConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    chat: ChatConfig = field(default_factory=ChatConfig)
    speech: SpeechConfig = field(default_factory=SpeechConfig)
    audio: AudioConfig = field(default_factory=AudioConfig)
    face: FaceConfig = field(default_factory=FaceConfig)
    commands: dict[str, Any] = field(default_factory=dict)
    """commands.NAME = { phrases, reply, motion, preempt, stop }: adds or overrides commands
    (checked by `babi.intents.commands_from_config`)."""
    plugins: dict[str, dict[str, Any]] = field(default_factory=dict)
    """plugins.NAME = { ... }: free-form settings handed to that plugin."""
    voice: VoiceConfig = field(default_factory=VoiceConfig)
    source: str = "<defaults>"
    base_dir: Path = field(default_factory=Path.cwd)

    def resolve(self, path: str) -> Path:
        """A path from the config, relative to the config file's directory."""
        p = Path(os.path.expanduser(path))
        return p if p.is_absolute() else self.base_dir / p


def load_config(path: str | Path | None = None) -> Config:
    """Load `path` (or the embedded defaults when None) into a `Config`."""
    if path is None:
        return Config()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config: {exc.strerror or exc}") from None
    return parse_config(text, source=str(path), base_dir=path.resolve().parent)


def parse_config(text: str, *, source: str = "<string>", base_dir: Path | None = None) -> Config:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    locator = _Locator(text, source)
    try:
        values = _build_fields(Config, data, "", locator, skip={"source", "base_dir"})
        _check_chat(values.get("chat", ChatConfig()), locator)
        if "commands" in values:
            from babi.intents import commands_from_config

            try:
                commands_from_config(values["commands"], source=source)
            except ConfigError as exc:
                name = str(exc).split("commands.", 1)[-1].split(" ", 1)[0].split(".", 1)[0].rstrip(":")
                raise ConfigError(f"{locator.where('commands.' + name)}: {str(exc).split(': ', 1)[-1]}") from None
        return Config(**values, source=source, base_dir=base_dir or Path.cwd())
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:  # pragma: no cover - a dataclass bug, not user input
        raise ConfigError(f"{source}: {exc}") from None


def _check_chat(chat: ChatConfig, locator: _Locator) -> None:
    if chat.timeout_s <= 0:
        raise locator.error("chat.timeout_s", f"must be > 0, got {chat.timeout_s}")
    if chat.history_turns < 0:
        raise locator.error("chat.history_turns", f"must be >= 0, got {chat.history_turns}")
    if chat.api_key_env and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", chat.api_key_env):
        raise locator.error(
            "chat.api_key_env",
            "must be the NAME of an environment variable (e.g. OPENAI_API_KEY), never the key itself",
        )


class _Locator:
    """Finds the line of a dotted key in the TOML text, for error messages."""

    def __init__(self, text: str, source: str) -> None:
        self.lines = text.splitlines()
        self.source = source

    def where(self, dotted: str) -> str:
        parts = dotted.split(".")
        leaf = re.escape(parts[-1])
        section = ".".join(parts[:-1])
        current = ""
        for number, line in enumerate(self.lines, start=1):
            stripped = line.strip()
            header = re.match(r"^\[\[?\s*([^\]]+?)\s*\]\]?", stripped)
            if header:
                current = header.group(1).replace('"', "").replace(" ", "")
                if current == dotted:
                    return f"{self.source}:{number}"
                continue
            if current == section and re.match(rf"^[\"']?{leaf}[\"']?\s*=", stripped):
                return f"{self.source}:{number}"
            if re.match(rf"^{re.escape(dotted)}\s*=", stripped):
                return f"{self.source}:{number}"
        return self.source

    def error(self, dotted: str, message: str) -> ConfigError:
        return ConfigError(f"{self.where(dotted)}: {dotted}: {message}")


def _build_fields(
    cls: type,
    data: Any,
    prefix: str,
    locator: _Locator,
    *,
    skip: set[str] = frozenset(),  # type: ignore[assignment]
) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise locator.error(prefix.rstrip("."), "must be a table")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in skip}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = f"{prefix}{unknown[0]}"
        raise locator.error(key, f"unknown key (known keys here: {', '.join(sorted(fields))})")
    values: dict[str, Any] = {}
    for name, value in data.items():
        key = f"{prefix}{name}"
        values[name] = _convert(hints[name], value, key, locator)
    if dataclasses.is_dataclass(cls):
        try:
            cls(**values)
        except ConfigError as exc:
            # A __post_init__ check: point at the key it names.
            message = str(exc)
            named = message.split(" ", 1)[0]
            raise ConfigError(f"{locator.where(named)}: {message}") from None
    return values


def _convert(hint: Any, value: Any, key: str, locator: _Locator) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        return hint(**_build_fields(hint, value, f"{key}.", locator))
    if origin is Literal:
        if value not in args:
            raise locator.error(key, f"must be one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise locator.error(key, f"must be a list, got {_kind(value)}")
        return tuple(_convert(args[0], item, f"{key}[{i}]", locator) for i, item in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise locator.error(key, f"must be a table, got {_kind(value)}")
        return {str(k): _convert(args[1], v, f"{key}.{k}", locator) for k, v in value.items()}
    if origin in (typing.Union, types.UnionType):
        for option in args:
            try:
                return _convert(option, value, key, locator)
            except ConfigError:
                continue
        raise locator.error(key, f"has the wrong type ({_kind(value)})")
    if hint is Any or hint is object:
        return value
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        options = [m.value for m in hint]
        if value not in options:
            raise locator.error(key, f"must be one of {', '.join(map(repr, options))}, got {value!r}")
        return hint(value)
    if hint is Path:
        if not isinstance(value, str) or not value:
            raise locator.error(key, f"must be a path (a non-empty string), got {_kind(value)}")
        return Path(os.path.expanduser(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise locator.error(key, f"must be true or false, got {_kind(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise locator.error(key, f"must be a whole number, got {_kind(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise locator.error(key, f"must be a number, got {_kind(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise locator.error(key, f"must be a string, got {_kind(value)}")
        return value
    raise locator.error(key, f"unsupported type {hint!r}")  # pragma: no cover


def _kind(value: Any) -> str:
    return {
        bool: "a boolean",
        int: "a number",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
    }.get(type(value), type(value).__name__) + f" ({value!r})"


def _one_of(key: str, value: str, options: tuple[str, ...]) -> None:
    if value not in options:
        raise ConfigError(f"{key} must be one of {', '.join(map(repr, options))}, got {value!r}")


def _positive(key: str, value: float) -> None:
    if isinstance(value, bool) or value <= 0:
        raise ConfigError(f"{key} must be > 0, got {value!r}")


def default_socket_path(env: typing.Mapping[str, str] | None = None) -> Path:
    env = os.environ if env is None else env
    if env.get("BABI_SOCKET"):
        return Path(env["BABI_SOCKET"])
    if env.get("RUNTIME_DIRECTORY"):
        return Path(env["RUNTIME_DIRECTORY"].split(":")[0]) / "babi.sock"
    if env.get("XDG_RUNTIME_DIR"):
        return Path(env["XDG_RUNTIME_DIR"]) / "babi" / "babi.sock"
    return Path(f"/tmp/babi-{os.getuid()}") / "babi.sock"


def socket_path(config: Config, override: str | None = None) -> Path:
    """--socket beats $BABI_SOCKET beats daemon.socket beats the runtime-dir default."""
    if override:
        return Path(override)
    if os.environ.get("BABI_SOCKET"):
        return Path(os.environ["BABI_SOCKET"])
    if config.daemon.socket:
        return config.resolve(config.daemon.socket)
    return default_socket_path()
