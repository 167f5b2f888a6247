"""Typed configuration, bound from TOML by pydantic (`config.toml` at the repo root documents it all).

Every section is a frozen pydantic model whose defaults are the embedded defaults, so babi
runs with no file at all. Each setting is declared once, here, with its bounds next to it;
the parts of babi take their section from this module. Binding is strict: an unknown key,
a wrong type, a value out of bounds or a broken cross-field rule is a `ConfigError` that
carries the dotted key and names the file and line. Secrets are never in the file: config
names the environment variable (or a 0600 file) that holds them.

This module imports nothing of babi's heavy parts (numpy, vosk, bleak, httpx), so reading
a config stays cheap; client commands such as `babi say` do not read it at all.
"""

from __future__ import annotations

import contextvars
import math
import os
import re
import tomllib
from collections.abc import Iterable, Mapping
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, TypeVar, get_args, get_origin

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    StrictStr,
    ValidationError,
    field_validator,
    model_validator,
)

from babi.errors import ConfigError
from babi.paths import default_socket_path, find_socket
from babi.transport.ble.config import APPLE_UUID, CONFIG_SECTION, MAC_ADDRESS, MODULES, BleModule, normalize_uuid

S = TypeVar("S", bound="Section")

Strings = Annotated[tuple[StrictStr, ...], Field(strict=False)]
"""A TOML list of strings (kept as a tuple, so sections stay hashable and frozen)."""

Seconds = Annotated[float, Field(gt=0, le=86_400, allow_inf_nan=False)]
"""A positive, finite duration (at most a day)."""


MAX_CONFIG_BYTES = 4 * 1024 * 1024

_BINDING: contextvars.ContextVar[bool] = contextvars.ContextVar("babi_config_binding", default=False)


class RuleError(ValueError):
    """A cross-field rule that failed; `key` is the field (in its section) the user should change."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


class Section(BaseModel):
    """Base of every config table: frozen, strict, no unknown keys.

    Built in code (``VadConfig(frame_ms=20)``), a bad value raises `ConfigError` naming the
    key under `prefix`, just as it does when it comes from a file.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, validate_default=False)
    prefix: ClassVar[str] = ""

    def __init__(self, **data: Any) -> None:
        if _BINDING.get():
            # Inside `load_config`: pydantic calls this for every nested table, and the
            # error must stay a ValidationError so its location covers the whole path.
            super().__init__(**data)
            return
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise _config_error(exc, root=type(self), prefix=self.prefix, source=None, locate=None) from None


# --- the daemon -------------------------------------------------------------------------


class DaemonConfig(Section):
    prefix: ClassVar[str] = "daemon"

    socket: StrictStr = ""
    """Control socket path; empty: $BABI_SOCKET, else $RUNTIME_DIRECTORY/babi.sock (systemd),
    else $XDG_RUNTIME_DIR/babi/babi.sock, else /tmp/babi-$UID/babi.sock."""
    socket_group: StrictStr = ""
    """Group that may use the socket (mode 0660); empty: owner only (0600)."""
    languages: Annotated[tuple[Literal["en", "zh"], ...], Field(strict=False, min_length=1)] = ("en", "zh")
    """Languages BaBi understands at once: every utterance is matched against the command
    lists of all of them and answered in its own; the first is used where an utterance
    shows no language of its own."""
    state_dir: StrictStr = ""
    """Where babi keeps what must survive a restart (reminders, schedule); empty:
    $BABI_STATE_DIR, else $STATE_DIRECTORY (systemd's StateDirectory=), else the user
    state dir (~/.local/state/babi)."""
    max_pending: Annotated[int, Field(gt=0, le=10_000)] = 64
    """Utterances waiting to be handled; beyond this a request is refused as busy."""
    request_timeout_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)] = 30.0
    max_connections: Annotated[int, Field(gt=0, le=1024)] = 32
    """Control-socket connections served at once; more are answered busy and closed."""
    idle_timeout_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)] = 30.0
    """A connection that sends no complete request for this long is closed."""
    plugin_dirs: Strings = ()
    """Directories of plugin modules, relative to the config file's directory; only these
    (and entry points) are imported, never a plugins/ directory of the current directory."""
    disabled_plugins: Strings = ()
    log_level: Literal["debug", "info", "warning", "error"] = "info"

    @field_validator("languages")
    @classmethod
    def _each_once(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(value)) != len(value):
            raise ValueError(f"lists a language twice: {list(value)}")
        return value

    @property
    def language(self) -> str:
        """The first of `languages`: what an utterance with no language of its own gets."""
        return self.languages[0]


# --- the body ---------------------------------------------------------------------------


class SerialConfig(Section):
    prefix: ClassVar[str] = "transport.serial"

    port: StrictStr = ""
    """e.g. /dev/ttyUSB0, /dev/rfcomm0, /dev/babi (udev symlink), or the emulator's pty."""
    baudrate: Annotated[int, Field(gt=0, le=4_000_000)] = 9600
    """The chip's UART runs 9600 8N1 (thesis 3.3); a pty ignores the rate."""
    open_timeout_s: Annotated[float, Field(gt=0, le=600, allow_inf_nan=False)] = 5.0


class BleConfig(Section):
    """The ``[transport.ble]`` table; empty strings mean "not set"."""

    prefix: ClassVar[str] = CONFIG_SECTION

    address: StrictStr = ""
    """The body's address (``AA:BB:CC:DD:EE:FF``; a UUID on macOS; `babi scan` lists them); wins over `name`."""
    name: StrictStr = ""
    """Advertised name to look for when no address is set (an HM-10 says "HMSoft")."""
    module: StrictStr = "hm10"
    """The UART bridge: "hm10" (FFE0/FFE1) or "nus" (Nordic UART)."""
    characteristic: StrictStr = ""
    """Write characteristic UUID; empty: the module's default (HM-10 FFE1, Nordic UART RX)."""
    notify_characteristic: StrictStr = ""
    """Where the chip's replies are notified (FFE1 on HM-10, 6E400003 on NUS); empty: don't listen."""
    write_with_response: bool = False
    """HM-10 modules only offer write-without-response; with-response waits for an ack per code."""
    scan_timeout_s: Annotated[float, Field(gt=0, le=600, allow_inf_nan=False)] = 10.0
    connect_timeout_s: Annotated[float, Field(gt=0, le=600, allow_inf_nan=False)] = 20.0
    write_timeout_s: Annotated[float, Field(gt=0, le=600, allow_inf_nan=False)] = 2.0
    """A write that hangs this long counts as a lost link, so the scheduler is never stuck."""
    adapter: StrictStr = ""
    """BlueZ adapter (``hci1``); empty: the default one."""

    @field_validator("address", "name", "adapter")
    @classmethod
    def _strip(cls, value: str) -> str:
        return value.strip()

    @field_validator("address")
    @classmethod
    def _is_an_address(cls, value: str) -> str:
        if value and not (MAC_ADDRESS.match(value) or APPLE_UUID.match(value)):
            raise ValueError(
                f"{value!r} is not a Bluetooth address (expected six hex pairs like 'AA:BB:CC:DD:EE:FF'; "
                "`babi scan` lists them)"
            )
        return value

    @field_validator("module")
    @classmethod
    def _is_a_module(cls, value: str) -> str:
        if value not in MODULES:
            raise ValueError(f"{value!r} is unknown (use one of: {', '.join(MODULES)})")
        return value

    @field_validator("characteristic", "notify_characteristic")
    @classmethod
    def _is_a_uuid(cls, value: str) -> str:
        if not value:
            return value
        try:
            return normalize_uuid(value)
        except ValueError:
            raise ValueError(
                f"{value!r} is not a Bluetooth UUID (use a 16-bit one like 'ffe1' or a full one like "
                "'6e400002-b5a3-f393-e0a9-e50e24dcca9e')"
            ) from None

    @property
    def preset(self) -> BleModule:
        return MODULES[self.module]

    @property
    def write_uuid(self) -> str:
        return self.characteristic or self.preset.write_characteristic

    @property
    def target(self) -> str:
        """How the wanted device is named in messages."""
        return self.address if self.address else f"named {self.name!r}"

    def bluez_args(self) -> dict[str, str]:
        return {"adapter": self.adapter} if self.adapter else {}


class LinkConfig(Section):
    prefix: ClassVar[str] = "transport.link"

    backoff_initial_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)] = 0.5
    backoff_max_s: Seconds = 30.0
    backoff_jitter: Annotated[float, Field(ge=0, lt=1)] = 0.2
    """Each wait is scaled by a random factor in [1 - jitter, 1 + jitter]."""

    @model_validator(mode="after")
    def _max_covers_initial(self) -> LinkConfig:
        if self.backoff_max_s < self.backoff_initial_s:
            raise RuleError(
                "backoff_max_s",
                f"must be >= transport.link.backoff_initial_s ({self.backoff_initial_s:g}), got {self.backoff_max_s:g}",
            )
        return self


class TransportConfig(Section):
    prefix: ClassVar[str] = "transport"

    kind: Literal["emulator", "serial", "ble"] = "emulator"
    serial: SerialConfig = SerialConfig()
    ble: BleConfig = BleConfig()
    link: LinkConfig = LinkConfig()

    @model_validator(mode="after")
    def _kind_has_its_settings(self) -> TransportConfig:
        if self.kind == "serial" and not self.serial.port:
            raise RuleError("serial.port", 'is empty but transport.kind is "serial" (set it, or pass --port)')
        if self.kind == "ble" and not (self.ble.address or self.ble.name):
            raise RuleError(
                "ble.address",
                "set transport.ble.address (find it with `babi scan`) or transport.ble.name "
                '(the advertised name, e.g. "HMSoft") when transport.kind is "ble"',
            )
        return self


class EmulatorConfig(Section):
    prefix: ClassVar[str] = "emulator"

    watchdog_s: Annotated[float, Field(ge=0, le=60, allow_inf_nan=False)] = 2.0
    log: StrictStr = ""
    """Write the in-process emulator's frame log (JSON lines) here; empty: no log."""


class MotionConfig(Section):
    prefix: ClassVar[str] = "motion"

    keepalive_s: Annotated[float, Field(ge=0, le=60, allow_inf_nan=False)] = 1.0
    policy: Literal["preempt", "queue"] = "preempt"
    max_queue: Annotated[int, Field(gt=0, le=1000)] = 8
    files: Strings = ()
    """Extra motion files (TOML), relative to the config file; they override built-ins."""


# --- talking ----------------------------------------------------------------------------

PERSONA = (
    "You are BaBi, a small friendly robot that unfolds from a phone-sized box, rolls on "
    "wheels, sings and dances. You talk with children and families. Be warm, curious and "
    "kind, never scary or rude. Answer in one or two short sentences of plain speech, "
    "with no lists, markdown or emoji, because your answer is spoken aloud."
)


class ChatConfig(Section):
    """The ``[chat]`` table."""

    prefix: ClassVar[str] = "chat"

    backend: StrictStr = "builtin"
    """"builtin", "openai", "ollama" or a plugin's backend name."""
    base_url: StrictStr = ""
    """Server root, e.g. ``http://127.0.0.1:11434`` (no ``/v1`` or ``/api``)."""
    model: StrictStr = ""
    """Model name the server knows, e.g. ``llama3.2:1b`` or ``gpt-4o-mini``."""
    api_key_env: StrictStr | None = None
    """NAME of the environment variable holding the Bearer key (never the key itself)."""
    timeout_s: Annotated[float, Field(gt=0, le=300, allow_inf_nan=False)] = 4.0
    """Deadline for a whole answer; after it the built-in responder answers."""
    history_turns: Annotated[int, Field(ge=0, le=100)] = 6
    """How many past exchanges are sent with each request."""
    persona: StrictStr = PERSONA
    """The system prompt."""
    max_tokens: Annotated[int, Field(gt=0, le=100_000)] = 120
    """Answer length cap sent to the server."""
    temperature: Annotated[float, Field(ge=0, le=2, allow_inf_nan=False)] = 0.7
    max_reply_kb: Annotated[int, Field(gt=0, le=16_384)] = 256
    """A server's answer longer than this is not read further (and the built-in answers)."""
    retry_s: Annotated[float, Field(ge=0, le=86_400, allow_inf_nan=False)] = 15.0
    """After a failure, the built-in answers at once for this long before the backend is
    tried again (so a dead or slow server does not make every answer slow)."""
    fallback: bool = True
    """Wrap a network backend in `FallbackChat` with the built-in responder."""
    extra: dict[str, Any] = Field(default_factory=dict)
    """Other ``chat.*`` settings, for plugin backends."""

    @field_validator("api_key_env")
    @classmethod
    def _names_a_variable(cls, value: str | None) -> str | None:
        if value is not None and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", value):
            raise ValueError("must be the NAME of an environment variable (e.g. OPENAI_API_KEY), never the key itself")
        return value

    @model_validator(mode="after")
    def _network_backend_has_a_server(self) -> ChatConfig:
        if self.backend in ("openai", "ollama") and not self.base_url:
            raise RuleError(
                "base_url", f'is empty but chat.backend is "{self.backend}" (e.g. "http://127.0.0.1:11434")'
            )
        if self.backend in ("openai", "ollama") and not self.model:
            raise RuleError("model", f'is empty but chat.backend is "{self.backend}" (e.g. "llama3.2:1b")')
        return self


SPEAKER_ENGINES = ("pyttsx3", "wavfile", "null", "wyoming")
PLAYERS = ("aplay", "record", "null")


class SpeechConfig(Section):
    """The ``[speech]`` table."""

    prefix: ClassVar[str] = "speech"

    engine: Literal["pyttsx3", "wavfile", "null", "wyoming"] = "pyttsx3"
    """"pyttsx3", "wavfile" (espeak-ng to WAV files), "null" or "wyoming" (a Wyoming TTS
    service at `uri`, with the local `fallback` engine behind it)."""
    voice: StrictStr = ""
    """Engine voice ("" = the engine's default; espeak-ng: "en", "cmn")."""
    voices: dict[str, StrictStr] = Field(default_factory=dict)
    """``speech.voices.LANG``: the voice for replies in LANG (en, zh); a language not named
    here gets the engine's own voice for it (espeak-ng: "cmn" for zh), English gets `voice`."""
    rate_wpm: Annotated[int, Field(gt=0, le=1000)] = 170
    volume: Annotated[float, Field(ge=0, le=1)] = 1.0
    """0.0-1.0 (pyttsx3)."""
    output: Literal["engine", "player", "auto"] = "auto"
    """(pyttsx3) "engine" (pyttsx3 plays), "player" (babi's player plays pyttsx3's WAV,
    interruptible), "auto" (player on Linux, engine elsewhere)."""
    player_command: Annotated[Strings, Field(min_length=1)] = ("aplay", "-q")
    """How "player" output plays a WAV."""
    wav_dir: StrictStr = ""
    """(wavfile) Where utterances go ("" = a babi-speech temp folder)."""
    realtime: bool = True
    """(wavfile, null) Speaking lasts as long as the audio would."""
    driver: StrictStr = ""
    """(pyttsx3) Driver name ("" = the platform's; "dummy" = silent)."""
    uri: StrictStr = ""
    """(wyoming) The service, e.g. "tcp://192.168.1.20:10200"."""
    fallback: Literal["pyttsx3", "wavfile", "null"] = "pyttsx3"
    """(wyoming) The local engine that speaks when the service cannot."""
    timeout_s: Annotated[float, Field(gt=0, le=300, allow_inf_nan=False)] = 3.0
    """(wyoming) Longest wait for an utterance's audio."""
    retry_s: Annotated[float, Field(ge=0, le=86_400, allow_inf_nan=False)] = 15.0
    """(wyoming) After a failure, the local engine speaks this long before the service is asked again."""

    @model_validator(mode="after")
    def _wyoming_has_a_service(self) -> SpeechConfig:
        if self.engine == "wyoming" and not self.uri:
            raise RuleError("uri", 'is empty but speech.engine is "wyoming" (e.g. "tcp://192.168.1.20:10200")')
        return self


class AudioConfig(Section):
    """The ``[audio]`` table: the player of the motions' audio tracks (sing, dance)."""

    prefix: ClassVar[str] = "audio"

    player: Literal["aplay", "record", "null"] = "aplay"
    """"aplay" (a command line), "record" (headless, keeps timing) or "null"."""
    command: Annotated[Strings, Field(min_length=1)] = ("aplay", "-q")
    """The command line for "aplay"; the file path is appended."""


class FaceConfig(Section):
    prefix: ClassVar[str] = "face"

    enabled: bool = True
    neutral: StrictStr = "pleasure"
    """Design shown when no answer carries an emotion."""
    play_motion: bool = True
    """After a chat answer with an emotion, play that design's motion if the body is open,
    connected and idle (never from closed: it would half open the body); false: never."""
    output: StrictStr = ""
    """Write the current face (SVG) here for a screen to show; empty: nowhere."""
    designs_dir: StrictStr = ""
    """Design store; empty: $BABI_DESIGN_DIR or the user data dir (shipped designs as fallback)."""
    lexicon: dict[str, Strings] = Field(default_factory=dict)
    """face.lexicon.EMOTION = ["word", ...]: more words that make an answer carry EMOTION."""


class CommandConfig(Section):
    """One ``[commands.NAME]`` table (`babi.intents.commands_from_config` builds the command)."""

    prefix: ClassVar[str] = "commands.NAME"

    phrases: dict[str, Strings]
    """Per language: ``{ en = [...], zh = [...] }``; a plain list is English."""
    reply: dict[str, StrictStr] = Field(default_factory=dict)
    """Per language; a plain string is English."""
    motion: StrictStr | None = None
    preempt: bool | None = None
    """True: abort a running motion; False: wait behind it; unset: ``motion.policy``."""
    stop: bool = False
    tolerance: Annotated[float | None, Field(ge=-100, le=100, allow_inf_nan=False)] = None
    """Voice: how far below the best other reading this command may score and still fire;
    unset: ``voice.decision.tolerance_moving`` or ``_still`` by what it moves."""

    @field_validator("phrases", mode="before")
    @classmethod
    def _plain_list_is_english(cls, value: Any) -> Any:
        return {"en": value} if isinstance(value, list | tuple) else value

    @field_validator("reply", mode="before")
    @classmethod
    def _plain_string_is_english(cls, value: Any) -> Any:
        return {"en": value} if isinstance(value, str) else value

    @field_validator("phrases")
    @classmethod
    def _has_phrases(cls, value: dict[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
        from babi.intents import normalize_text

        if not any(value.values()):
            raise ValueError("has no phrases")
        for lang, phrases in value.items():
            for phrase in phrases:
                if not normalize_text(phrase):
                    raise ValueError(f"phrase {phrase!r} ({lang}) is empty after normalisation")
        return value


# --- hearing ----------------------------------------------------------------------------


class AsrMode(StrEnum):
    GRAMMAR = "grammar"
    FREE = "free"
    BOTH = "both"


class VadConfig(Section):
    prefix: ClassVar[str] = "voice.vad"

    aggressiveness: Annotated[int, Field(ge=0, le=3)] = 3
    """webrtcvad mode 0 (least) .. 3 (most aggressive at calling frames non-speech)."""
    frame_ms: Literal[10, 20, 30] = 30
    speech_start_ms: Annotated[int, Field(ge=0, le=10_000)] = 90
    """Consecutive speech needed to open an utterance."""
    pre_roll_ms: Annotated[int, Field(ge=0, le=10_000)] = 300
    """Audio kept from before the onset."""
    end_silence_ms: Annotated[int, Field(ge=0, le=10_000)] = 500
    """Non-speech that ends an utterance."""
    min_speech_ms: Annotated[int, Field(ge=0, le=60_000)] = 150
    """Utterances with less voiced audio are dropped."""
    max_utterance_ms: Annotated[int, Field(ge=0, le=600_000)] = 10_000
    """An utterance is cut here, whatever follows."""

    @model_validator(mode="after")
    def _lengths_fit(self) -> VadConfig:
        if self.end_silence_ms < self.frame_ms:
            raise RuleError(
                "end_silence_ms", f"must be at least one frame ({self.frame_ms} ms), got {self.end_silence_ms}"
            )
        if self.max_utterance_ms <= self.speech_start_ms:
            raise RuleError(
                "max_utterance_ms", f"must be longer than voice.vad.speech_start_ms ({self.speech_start_ms} ms)"
            )
        return self


class AsrConfig(Section):
    prefix: ClassVar[str] = "voice.asr"

    model_path: Annotated[Path | None, Field(strict=False)] = None
    """None: ``$BABI_VOSK_MODEL``, then the installed model for `lang`."""
    lang: StrictStr = "en"
    mode: Annotated[AsrMode, Field(strict=False)] = AsrMode.BOTH
    sample_rate: Literal[16000] = 16000
    """Sources resample to it."""
    renew_after_s: Annotated[float, Field(ge=0, le=86_400, allow_inf_nan=False)] = 10.0
    """Replace each KaldiRecognizer with a fresh one, between utterances, once it has
    decoded this much audio: its decoding graph cache grows (RSS), and a fresh one
    expands it again (CPU): at every utterance (0.5) half the CPU; never (0) about 100 MB more than 10
    at the median (docs/voice.md, "Memory"; vosk then renews after about 10 minutes)."""
    batch_ms: Annotated[int, Field(ge=0, le=2_000)] = 240
    """Audio sent at a time to the recognizers read only at the end of an utterance (the
    free one, the cleaned audio's grammar; the grammar recognizer whose partials end a
    command hears every frame): in real time a frame at a time cost the free one 20 %
    more CPU than 240 ms batches (docs/voice.md, "Seventh round"); 0: every frame."""
    command_end_silence_ms: Annotated[int, Field(ge=0, le=10_000)] = 150
    """When the grammar partial is a whole command sentence, end the utterance after this
    much silence (as the VAD counts it: about 90 ms after the true end of speech)
    instead of the VAD's ``end_silence_ms``, and decide at once; 0 turns it off
    (docs/voice.md, "Endpointing")."""
    continued_end_silence_ms: Annotated[int, Field(ge=0, le=10_000)] = 300
    """The same for a command sentence the speaker may still be continuing (it does not
    end in a tail: "please dance" may go on "for me"): the longer of the two applies."""
    command_stable_ms: Annotated[int, Field(ge=0, le=10_000)] = 600
    """When the grammar partial has been the same whole command sentence for this much
    audio the VAD calls speech, and the newest audio is well below the speaker's level,
    end the utterance: steady noise and babble are speech to the VAD, and the silence
    rules never come (docs/voice.md, "Fourth round"); 0 turns it off."""
    max_active: Annotated[int | None, Field(ge=200, le=100_000)] = None
    """The most decoder states kept per frame (Kaldi's ``--max-active``), for every
    recognizer of the model; None: the model's own (3000 for the small English model).
    Lower costs less CPU and may hear less (docs/voice.md, "Fifth round")."""
    backend: Literal["vosk", "wyoming"] = "vosk"
    """"vosk" (in-process) or "wyoming": a Wyoming speech-to-text service at `uri`
    (faster-whisper, or `babi serve asr` on a bigger machine)."""
    uri: StrictStr = ""
    timeout_s: Annotated[float, Field(gt=0, le=300, allow_inf_nan=False)] = 2.0
    """(wyoming) Longest wait for each step: connect, a partial, the transcript."""
    retry_s: Annotated[float, Field(ge=0, le=86_400, allow_inf_nan=False)] = 15.0
    """(wyoming) After a failure, the local recognizer answers this long before a retry."""
    fallback: bool = True
    """(wyoming) Keep the local vosk recognizer loaded, to answer whenever the service cannot."""

    @model_validator(mode="after")
    def _wyoming_has_a_service(self) -> AsrConfig:
        if self.backend == "wyoming" and not self.uri:
            raise RuleError("uri", 'is empty but voice.asr.backend is "wyoming" (e.g. "tcp://192.168.1.20:10300")')
        return self

    @field_validator("model_path")
    @classmethod
    def _expand_user(cls, value: Path | None) -> Path | None:
        return value.expanduser() if value is not None else None


class DecisionConfig(Section):
    """Command or chat on the grammar recognizer's n best readings (`babi.voice.decision`)."""

    prefix: ClassVar[str] = "voice.decision"

    alternatives: Annotated[int, Field(ge=1, le=100)] = 10
    """How many readings the grammar recognizer reports per utterance."""
    tolerance_moving: Annotated[float, Field(ge=-100, le=100, allow_inf_nan=False)] = -2.0
    """How far (vosk score units) a command that moves the body may fall below the best
    other reading and still fire."""
    tolerance_still: Annotated[float, Field(ge=-100, le=100, allow_inf_nan=False)] = 4.0
    """The same for commands that move nothing (stop): a false stop is harmless, a missed
    one is not."""
    sink_words: Annotated[int, Field(ge=0, le=100_000)] = 1000
    """Common words in the grammar besides the command sentences (0: none)."""
    command_weight: Annotated[int, Field(ge=1, le=50)] = 1
    """How many times each command sentence is listed in the grammar: vosk's bigram
    estimate then favours command paths over sink words."""
    free_agreement: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 75.0
    """How similar (rapidfuzz ratio, 0-100) the free recognizer's text must be to one of
    a moving command's sentences, and closer to it than to any other command's, for that
    command to fire when the grammar's margin alone was not enough (0: never)."""
    cleaned_grammar: bool = True
    """A second grammar recognizer hears the noise-suppressed audio; a moving command
    whose margin fell short fires when its margin there makes up the shortfall."""
    negation_sentences: bool = True
    """The grammar lists every command phrase after each negation of the language
    ("don't open up") as a chat sentence, a rival reading the margin is taken against."""


class CleanupConfig(Section):
    """What the WebRTC cleanup stage does (`babi.voice.cleanup`)."""

    prefix: ClassVar[str] = "voice"

    noise_suppression: Annotated[int, Field(ge=0, le=4)] = 4
    """0 off, 1 (mild) .. 4 (strongest): for the free recognizer's audio only (docs/voice.md)."""
    auto_gain_dbfs: Annotated[int, Field(ge=0, le=31)] = 0
    """0 off, else the level 1..31 dB below full scale the gain aims at."""

    @property
    def enabled(self) -> bool:
        return bool(self.noise_suppression or self.auto_gain_dbfs)


WAKE_MODELS = ("okay_nabu", "hey_jarvis", "hey_mycroft", "alexa")
"""pymicro-wakeword's built-in models."""


class WakeConfig(Section):
    """The ``[voice.wake]`` table: an optional wake word (`babi.voice.wake`)."""

    prefix: ClassVar[str] = "voice.wake"

    enabled: bool = False
    """Off, as in the thesis (4.2): BaBi acts on everything it hears."""
    engine: Literal["micro", "wyoming"] = "micro"
    """"micro": pymicro-wakeword in-process; "wyoming": a wake word service at `uri`."""
    model: StrictStr = "okay_nabu"
    """micro: okay_nabu, hey_jarvis, hey_mycroft or alexa; wyoming: the service's name for
    it (openWakeWord: ok_nabu, hey_jarvis, hey_mycroft, alexa, hey_rhasspy)."""
    uri: StrictStr = ""
    timeout_s: Annotated[float, Field(gt=0, le=300, allow_inf_nan=False)] = 2.0
    retry_s: Annotated[float, Field(ge=0, le=86_400, allow_inf_nan=False)] = 15.0
    fallback: bool = True
    """(wyoming) Detect locally (pymicro-wakeword, same model) while the service is down."""
    window_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)] = 8.0
    """After the wake word (or an utterance acted on), listen this long."""
    bypass: Literal["none", "stop", "commands"] = "stop"
    """What needs no wake word: nothing, the stop words, or every command."""

    @model_validator(mode="after")
    def _model_and_service(self) -> WakeConfig:
        if self.engine == "micro" and self.model not in (*WAKE_MODELS, "ok_nabu"):
            raise RuleError(
                "model", f"{self.model!r} is not a built-in pymicro-wakeword model ({', '.join(WAKE_MODELS)})"
            )
        if self.enabled and self.engine == "wyoming" and not self.uri:
            raise RuleError("uri", 'is empty but voice.wake.engine is "wyoming" (e.g. "tcp://192.168.1.20:10400")')
        return self


class VoiceConfig(Section):
    prefix: ClassVar[str] = "voice"

    input: Literal["none", "mic"] = "none"
    """"mic": the daemon listens to the microphone all the time; "none": text only (and
    `babi listen FILE` requests)."""
    device: StrictStr = ""
    """Microphone: a device name, part of one, or an index; empty: the system default."""
    half_duplex: bool = True
    """While BaBi speaks, ignore what the microphone hears except the stop words."""
    stop_words: Annotated[Strings, Field(min_length=1)] = ("stop",)
    noise_suppression: Annotated[int, Field(ge=0, le=4)] = 4
    """WebRTC noise suppression of what the free (chat) recognizer hears: 0 off, 1 (mild)
    .. 4. The VAD and the command recognizer hear the audio as it came: suppression cost
    them accuracy and latency on the tuning split (docs/voice.md, "Noise suppression")."""
    auto_gain_dbfs: Annotated[int, Field(ge=0, le=31)] = 0
    """WebRTC automatic gain towards this many dB below full scale: 0 off, 1 .. 31."""
    vad: VadConfig = VadConfig()
    asr: AsrConfig = AsrConfig()
    wake: WakeConfig = WakeConfig()
    decision: DecisionConfig = DecisionConfig()

    @property
    def cleanup(self) -> CleanupConfig:
        """What `VoiceFrontEnd(cleanup=...)` takes."""
        return CleanupConfig(noise_suppression=self.noise_suppression, auto_gain_dbfs=self.auto_gain_dbfs)


# --- other front doors -----------------------------------------------------------------


class MqttConfig(Section):
    """The ``[mqtt]`` table: BaBi on a broker, as a Home Assistant device (`babi.mqtt`)."""

    prefix: ClassVar[str] = "mqtt"

    enabled: bool = False
    host: StrictStr = "localhost"
    port: Annotated[int, Field(ge=1, le=65535)] = 1883
    username: StrictStr = ""
    password_env: StrictStr = ""
    """NAME of the environment variable that holds the password (e.g. BABI_MQTT_PASSWORD)."""
    password_file: StrictStr = ""
    """A file whose first line is the password; must be mode 0600 (or 0400)."""
    tls: bool = False
    tls_ca_file: StrictStr = ""
    """CA bundle that signed the broker's certificate; empty: the system's CAs."""
    tls_cert_file: StrictStr = ""
    """Client certificate, for brokers that require one (with tls_key_file)."""
    tls_key_file: StrictStr = ""
    tls_insecure: bool = False
    """Do not check the broker's certificate or host name (a test broker only)."""
    node_id: StrictStr = ""
    """Names this robot on the broker (topics babi/<node_id>/..., HA unique ids); empty:
    the host name. Several robots on one broker need different node ids."""
    topic_prefix: StrictStr = "babi"
    discovery: bool = True
    discovery_prefix: StrictStr = "homeassistant"
    keepalive_s: Annotated[int, Field(ge=5, le=3600)] = 30
    backoff_initial_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)] = 1.0
    backoff_max_s: Seconds = 60.0
    stop_on_disconnect: bool = True
    """When the broker goes away while a motion started over MQTT plays, stop it: whoever
    started it can no longer stop it."""

    @field_validator("password_env")
    @classmethod
    def _names_a_variable(cls, value: str) -> str:
        if value and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", value):
            raise ValueError(
                "must be the NAME of an environment variable (e.g. BABI_MQTT_PASSWORD), never the password itself"
            )
        return value

    @field_validator("node_id")
    @classmethod
    def _is_an_id(cls, value: str) -> str:
        if value and not re.fullmatch(r"[A-Za-z0-9_-]+", value):
            raise ValueError(f"may hold only letters, digits, _ and - (it is part of topics and ids), got {value!r}")
        return value

    @field_validator("topic_prefix", "discovery_prefix")
    @classmethod
    def _is_a_topic(cls, value: str) -> str:
        if not value or any(c in value for c in "+#\x00") or value.startswith("/") or value.endswith("/"):
            raise ValueError(f"must be a topic without wildcards or a leading/trailing '/', got {value!r}")
        return value

    @model_validator(mode="after")
    def _settings_agree(self) -> MqttConfig:
        if self.password_env and self.password_file:
            raise RuleError("password_file", "is set and so is mqtt.password_env; choose one")
        if self.tls_cert_file and not self.tls_key_file:
            raise RuleError("tls_cert_file", "needs mqtt.tls_key_file (the client certificate's key) too")
        if self.tls_key_file and not self.tls_cert_file:
            raise RuleError("tls_key_file", "needs mqtt.tls_cert_file (the client certificate) too")
        if self.backoff_max_s < self.backoff_initial_s:
            raise RuleError("backoff_max_s", f"must be >= mqtt.backoff_initial_s ({self.backoff_initial_s:g})")
        return self

    @property
    def node(self) -> str:
        """The node id in use: the configured one, else the host name made topic-safe."""
        if self.node_id:
            return self.node_id
        import socket

        return re.sub(r"[^a-z0-9_-]+", "_", socket.gethostname().split(".")[0].lower()).strip("_") or "babi"


# --- the web pages ----------------------------------------------------------------------


class WebConfig(Section):
    """The ``[web]`` table: where the face page, control page and event stream are served."""

    prefix: ClassVar[str] = "web"

    enabled: bool = True
    host: StrictStr = "127.0.0.1"
    """Bind address. Loopback (127.0.0.1, ::1, localhost) needs no token; any other address
    does (``babi web url`` prints the URL with it)."""
    port: Annotated[int, Field(ge=0, le=65535)] = 8765
    """TCP port; 0 lets the system choose a free one (tests); ``babi status`` shows it."""
    token_file: StrictStr = ""
    """Where the access token lives (mode 0600); empty: ``web-token`` in the state dir."""
    allowed_origins: Strings = ()
    """Origins besides the server's own whose pages may open the event stream or post
    requests, e.g. ``"http://192.168.1.20:8080"``."""
    max_clients: Annotated[int, Field(ge=1, le=10_000)] = 16
    """Event-stream connections at once; more are refused with 503."""
    client_queue: Annotated[int, Field(ge=1, le=1_000_000)] = 256
    """Messages buffered per event-stream client; beyond this its oldest is dropped."""
    send_timeout_s: Annotated[float, Field(gt=0, le=600, allow_inf_nan=False)] = 5.0
    """A client that takes longer than this to take one message is disconnected."""
    body_hz: Annotated[float, Field(ge=1, le=100, allow_inf_nan=False)] = 25.0
    """Body-state frames per second on the event stream while the body moves."""

    @field_validator("host")
    @classmethod
    def _has_a_host(cls, value: str) -> str:
        if not value.strip():
            raise ValueError("must not be empty (127.0.0.1 for this machine only)")
        return value.strip()

    @field_validator("allowed_origins")
    @classmethod
    def _are_origins(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        for origin in value:
            if not re.fullmatch(r"https?://[^/\s]+", origin):
                raise ValueError(
                    f"{origin!r} must look like http://host:port (scheme, host, optional port; no path "
                    "or trailing slash)"
                )
        return value


# --- the whole file ---------------------------------------------------------------------


class Config(Section):
    daemon: DaemonConfig = DaemonConfig()
    transport: TransportConfig = TransportConfig()
    emulator: EmulatorConfig = EmulatorConfig()
    motion: MotionConfig = MotionConfig()
    chat: ChatConfig = ChatConfig()
    speech: SpeechConfig = SpeechConfig()
    audio: AudioConfig = AudioConfig()
    face: FaceConfig = FaceConfig()
    commands: dict[str, CommandConfig] = Field(default_factory=dict)
    """commands.NAME = { phrases, reply, motion, preempt, stop }: adds or overrides commands."""
    plugins: dict[str, dict[str, Any]] = Field(default_factory=dict)
    """plugins.NAME = { ... }: free-form settings handed to that plugin."""
    voice: VoiceConfig = VoiceConfig()
    mqtt: MqttConfig = MqttConfig()
    web: WebConfig = WebConfig()

    _source: str = PrivateAttr(default="<defaults>")
    _base_dir: Path = PrivateAttr(default_factory=Path.cwd)
    _locator: _Locator | None = PrivateAttr(default=None)

    @property
    def source(self) -> str:
        """The file this came from, or ``<defaults>``."""
        return self._source

    @property
    def base_dir(self) -> Path:
        """Relative paths in the file are relative to this (the file's directory)."""
        return self._base_dir

    def resolve(self, path: str) -> Path:
        """A path from the config, relative to the config file's directory."""
        p = Path(os.path.expanduser(path))
        return p if p.is_absolute() else self.base_dir / p

    def where(self, key: str) -> str:
        """``file:line`` of `key` (just the file when it is not written there)."""
        return self._locator.where(key) if self._locator is not None else self.source

    def error(self, key: str, message: str) -> ConfigError:
        """A `ConfigError` about `key`, for rules only the running daemon can check
        (a command's motion exists once plugins have loaded)."""
        return ConfigError(f"{self.where(key)}: {key}: {message}", key=key)

    def with_values(self, overrides: Mapping[str, Any]) -> Config:
        """This config with `overrides` (nested tables) merged in and checked again."""
        data = _merge(self.model_dump(exclude_unset=True), overrides)
        return _bind(data, source=self.source, base_dir=self.base_dir, locator=self._locator)


def bind_section(model: type[S], data: Any, *, key: str, source: str) -> S:
    """`data` (one table, e.g. from a plugin) checked as `model`; errors name `key` in `source`."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: {key}: must be a table, got {_kind(data)}", key=key)
    token = _BINDING.set(True)
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        raise _config_error(exc, root=model, prefix=key, source=source, locate=None) from None
    finally:
        _BINDING.reset(token)


def load_config(path: str | Path | None = None, *, overrides: Mapping[str, Any] | None = None) -> Config:
    """Load `path` (or the embedded defaults when None) into a `Config`; `overrides`
    (from the command line) are merged in before checking, so their rules hold too."""
    if path is None:
        return _bind(dict(overrides or {}), source="<defaults>", base_dir=Path.cwd(), locator=None)
    path = Path(path)
    try:
        with path.open("rb") as file:
            raw = file.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config: {exc.strerror or exc}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: over {MAX_CONFIG_BYTES // 1024 // 1024} MiB; not a config file")
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ConfigError(f"{path}: the file is UTF-16 text (it starts with a byte order mark); save it as UTF-8")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not a UTF-8 text file (byte {exc.start} is {raw[exc.start : exc.start + 1]!r}); "
            "a config is TOML text, saved as UTF-8"
        ) from None
    return parse_config(text, source=str(path), base_dir=path.resolve().parent, overrides=overrides)


def parse_config(
    text: str, *, source: str = "<string>", base_dir: Path | None = None, overrides: Mapping[str, Any] | None = None
) -> Config:
    if "\x00" in text:
        raise ConfigError(f"{source}: not a text file (it holds NUL bytes); a config is TOML text, saved as UTF-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: not a babi config: arrays or tables nested too deeply") from None
    except ValueError:  # an integer of more digits than Python converts
        long = re.search(r"\d{1000,}", text)
        where = f"{source}:{text.count(chr(10), 0, long.start()) + 1}" if long else source
        digits = f"{len(long.group())} digits" if long else "too many digits"
        raise ConfigError(f"{where}: not a babi config: a number with {digits}") from None
    if overrides:
        data = _merge(data, overrides)
    return _bind(data, source=source, base_dir=base_dir or Path.cwd(), locator=_Locator(text, source))


def _bind(data: dict[str, Any], *, source: str, base_dir: Path, locator: _Locator | None) -> Config:
    token = _BINDING.set(True)
    try:
        config = Config.model_validate(data)
    except ValidationError as exc:
        raise _config_error(
            exc, root=Config, prefix="", source=source, locate=locator.where if locator else None
        ) from None
    finally:
        _BINDING.reset(token)
    config._source = source
    config._base_dir = base_dir
    config._locator = locator
    return config


def _merge(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


# --- errors that say where --------------------------------------------------------------


def _config_error(
    exc: ValidationError, *, root: type[BaseModel], prefix: str, source: str | None, locate: Any | None
) -> ConfigError:
    """The first error of `exc` as babi says it: ``file:line: key: what is wrong``."""
    error = exc.errors(include_url=False)[0]
    loc = [str(part) for part in error["loc"]]
    ctx = error.get("ctx") or {}
    cause = ctx.get("error")
    if isinstance(cause, RuleError):
        loc.append(cause.key)
    key = ".".join(part for part in [prefix, *loc] if part)
    known = _known_keys(root, error["loc"][:-1]) if error["type"] == "extra_forbidden" else ()
    message = _message(error, cause, known=known, field=_field_at(root, error["loc"]))
    where = locate(key) if locate is not None else (source or "")
    return ConfigError(f"{where}: {key}: {message}" if where else f"{key}: {message}", key=key)


def _known_keys(root: type[BaseModel], loc: tuple[int | str, ...]) -> Iterable[str]:
    """The keys the table at `loc` may hold, for "unknown key" errors."""
    model: type[BaseModel] = root
    parts = list(loc)
    while parts:
        field = model.model_fields.get(str(parts.pop(0)))
        if field is None:
            return ()
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            model = annotation
            continue
        args = get_args(annotation)
        if get_origin(annotation) is dict and args and isinstance(args[1], type) and issubclass(args[1], BaseModel):
            model = args[1]
            if parts:
                parts.pop(0)  # the table's own name (commands.NAME)
            continue
        return ()
    return sorted(model.model_fields)


def _field_at(root: type[BaseModel], loc: tuple[int | str, ...]) -> Any:
    """The pydantic FieldInfo at `loc`, or None (inside a list, a free-form table, ...)."""
    model: Any = root
    field = None
    parts = list(loc)
    while parts:
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        field = model.model_fields.get(str(parts.pop(0)))
        if field is None:
            return None
        annotation = field.annotation
        args = get_args(annotation)
        if get_origin(annotation) is dict and args and parts:
            parts.pop(0)
            annotation = args[1]
        model = annotation
    return field


def _range(field: Any) -> tuple[Any, Any] | None:
    """(lowest, highest) allowed, when the field declares both bounds."""
    low = high = None
    for item in getattr(field, "metadata", ()):
        low = getattr(item, "ge", low)
        high = getattr(item, "le", high)
    return (low, high) if low is not None and high is not None else None


def _message(error: Any, cause: BaseException | None, *, known: Iterable[str], field: Any = None) -> str:
    kind = error["type"]
    ctx = error.get("ctx") or {}
    value = error.get("input")
    if kind == "extra_forbidden":
        return "unknown key" + (f" (known keys here: {', '.join(known)})" if known else "")
    if kind == "missing":
        return "is required"
    if isinstance(cause, ValueError):
        return str(cause)
    simple = {
        "int_type": "must be a whole number",
        "int_from_float": "must be a whole number",
        "float_type": "must be a number",
        "bool_type": "must be true or false",
        "string_type": "must be a string",
        "tuple_type": "must be a list",
        "list_type": "must be a list",
        "dict_type": "must be a table",
        "model_type": "must be a table",
        "model_attributes_type": "must be a table",
        "finite_number": "must be a finite number",
        "path_type": "must be a path (a string)",
        "enum": f"must be one of {ctx.get('expected', '')}",
    }
    if kind in simple:
        return f"{simple[kind]}, got {_kind(value)}"
    if kind == "literal_error":
        return f"must be one of {str(ctx.get('expected', '')).replace(' or ', ', ')}, got {value!r}"
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
    span = _range(field)
    if kind in bounds and span is not None and getattr(field, "annotation", None) is int:
        return f"must be {span[0]}..{span[1]}, got {value!r}"
    if kind in bounds:
        limit = next(iter(ctx.values()), "")
        shown = f"{limit:g}" if isinstance(limit, int | float) else limit
        return f"must be {bounds[kind]} {shown}, got {value!r}"
    if kind == "too_short":
        return "must not be empty"
    if kind == "string_pattern_mismatch":
        return f"{value!r} does not have the expected form ({ctx.get('pattern', '')})"
    return str(error["msg"]).removeprefix("Value error, ")


def _kind(value: Any) -> str:
    names = {bool: "a boolean", int: "a number", float: "a number", str: "a string", list: "a list", dict: "a table"}
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return names.get(type(value), type(value).__name__) + f" ({value!r})"


class _Locator:
    """Finds the line of a dotted key in the TOML text, for error messages."""

    def __init__(self, text: str, source: str) -> None:
        self.lines = text.splitlines()
        self.source = source

    def where(self, dotted: str) -> str:
        parts = dotted.split(".")
        for depth in range(len(parts), 0, -1):
            line = self._line(".".join(parts[:depth]))
            if line is not None:
                return f"{self.source}:{line}"
        return self.source

    def _line(self, dotted: str) -> int | None:
        parts = dotted.split(".")
        leaf = re.escape(parts[-1])
        section = ".".join(parts[:-1])
        current = ""
        for number, line in enumerate(self.lines, start=1):
            stripped = line.strip()
            header = re.match(r"^\[\[?\s*([^\]]+?)\s*\]\]?", stripped)
            if header:
                current = header.group(1).replace('"', "").replace("'", "").replace(" ", "")
                if current == dotted:
                    return number
                continue
            if current == section and re.match(rf"^[\"']?{leaf}[\"']?\s*=", stripped):
                return number
            if re.match(rf"^{re.escape(dotted)}\s*=", stripped):
                return number
            if (
                section
                and current == ".".join(parts[:-2])
                and re.match(rf"^{re.escape(parts[-2])}\s*=.*\b{leaf}\b", stripped)
            ):
                return number
        return None


def state_dir(config: Config, env: Mapping[str, str] | None = None) -> Path:
    """$BABI_STATE_DIR beats daemon.state_dir beats $STATE_DIRECTORY (systemd) beats the
    user state dir (`babi.paths.resolve_state_dir`)."""
    from babi.paths import resolve_state_dir

    return resolve_state_dir(config.daemon.state_dir, config.base_dir, env)


def socket_path(config: Config | None, override: str | None = None, *, client: bool = False) -> Path:
    """--socket beats $BABI_SOCKET beats daemon.socket beats the runtime-dir default; a
    `client` also finds the system service's socket (`babi.paths.find_socket`)."""
    if override:
        return Path(override)
    if os.environ.get("BABI_SOCKET"):
        return Path(os.environ["BABI_SOCKET"])
    if config is not None and config.daemon.socket:
        return config.resolve(config.daemon.socket)
    return find_socket() if client else default_socket_path()
