"""babi's own exceptions.

Every failure a user can cause (a bad code, a broken motion file, a dead link) is one of
these, with a message that names what was wrong, so callers can catch `BabiError` and
report it without a traceback.
"""

from __future__ import annotations


class BabiError(Exception):
    """Base of every error babi raises on purpose."""


class ProtocolError(BabiError):
    """A motor code that is not six valid characters."""

    def __init__(self, message: str, *, text: str = "", position: int | None = None) -> None:
        super().__init__(message)
        self.text = text
        self.position = position


class MotionError(BabiError):
    """A motion that cannot be loaded or played."""


class MotionLoadError(MotionError):
    """A motion definition that fails validation; the message names file, motion, step, field."""


class UnknownMotionError(MotionError):
    """A motion name that is not in the library."""


class TransportError(BabiError):
    """The link to the body failed (cannot open, write failed, link lost)."""


class LinkLostError(TransportError):
    """An open link went away (serial EOF, BLE disconnect, write error)."""


class ConfigError(BabiError):
    """A config file or value that is wrong; the message names the key and the file.

    `key` is the dotted key (``chat.timeout_s``) when one is to blame, for callers that
    act on it (a test, a config editor) without reading the message.
    """

    def __init__(self, message: str, *, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key


class ModelError(BabiError):
    """A speech model that is missing, fails verification or cannot be fetched."""


class AudioError(BabiError):
    """An audio source that cannot be opened or read (device, PortAudio, file format)."""


class DesignError(BabiError):
    """A design, case base or design-store file or request that is wrong; names the file or field."""


class ChatError(BabiError):
    """A chat backend failed: unreachable, too slow, an HTTP error or a malformed answer."""


class SpeechError(BabiError):
    """A speech engine or audio player cannot run (no espeak-ng, no pyttsx3 driver, no player)."""


class BusyError(BabiError):
    """A bounded queue is full: the request is refused at the entry instead of waiting without end."""


class ServiceError(BabiError):
    """A remote voice service (Wyoming ASR, TTS, wake word) is unreachable, too slow or answered wrongly."""
