"""The chip protocol: six ASCII characters per command (thesis 3.4.3, Fig. 34).

Characters 1-5 drive the five motors in a fixed order; each is ``0`` (stop), ``2``
(positive rotation) or ``1`` (reverse rotation). Character 6 is ``+``, the end of the
command. A code holds until the next one, so timing is the host's job.

`MotorCode` is the only thing a transport accepts: constructing one validates it, so a
malformed string can never reach the wire.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

from babi.errors import ProtocolError

CODE_LENGTH = 6
TERMINATOR = "+"


class Motor(enum.IntEnum):
    """The five motors, valued by their character position in a code (0-based)."""

    CAMERA_LIFT = 0
    LEFT_WHEEL = 1
    RIGHT_WHEEL = 2
    LOWER_JOINT = 3
    UPPER_JOINT = 4

    @property
    def key(self) -> str:
        """The lower-case name used in TOML files, JSON and logs (``left_wheel``)."""
        return self.name.lower()

    @classmethod
    def from_key(cls, key: str) -> Motor:
        try:
            return cls[key.upper()]
        except KeyError:
            names = ", ".join(m.key for m in cls)
            raise ProtocolError(f"unknown motor {key!r} (motors: {names})", text=key) from None


class Drive(enum.Enum):
    """What one motor does; the value is its character on the wire."""

    STOP = "0"
    REVERSE = "1"
    FORWARD = "2"

    @property
    def key(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, value: str | int) -> Drive:
        """Accept the wire character (``"2"`` or ``2``) or the name (``"forward"``)."""
        text = str(value).strip().lower()
        for drive in cls:
            if text in (drive.value, drive.key):
                return drive
        if text in ("positive", "fwd"):
            return cls.FORWARD
        if text in ("reverse", "rev", "back", "backward"):
            return cls.REVERSE
        raise ProtocolError(f"unknown drive {value!r} (use stop/forward/reverse or 0/2/1)", text=str(value))


MOTORS: tuple[Motor, ...] = tuple(Motor)


@dataclass(frozen=True, slots=True)
class MotorCode:
    """One validated command: a drive for each of the five motors."""

    drives: tuple[Drive, Drive, Drive, Drive, Drive]

    def __post_init__(self) -> None:
        if len(self.drives) != len(MOTORS) or not all(isinstance(d, Drive) for d in self.drives):
            raise ProtocolError(f"a motor code needs exactly {len(MOTORS)} drives, got {self.drives!r}")

    @classmethod
    def parse(cls, text: str | bytes) -> MotorCode:
        """Parse ``"00002+"``; any deviation raises `ProtocolError` naming character and position."""
        if isinstance(text, bytes):
            try:
                text = text.decode("ascii")
            except UnicodeDecodeError as exc:
                raise ProtocolError(
                    f"motor code {text!r} has a non-ASCII byte at position {exc.start + 1}",
                    text=repr(text),
                    position=exc.start + 1,
                ) from None
        if len(text) != CODE_LENGTH:
            raise ProtocolError(
                f"motor code {text!r} has {len(text)} characters, expected {CODE_LENGTH} "
                f"(five motor digits and '+', e.g. '00002+')",
                text=text,
            )
        drives = []
        for index, char in enumerate(text[:-1]):
            if char not in "012":
                motor = MOTORS[index]
                raise ProtocolError(
                    f"motor code {text!r}: bad character {char!r} at position {index + 1} "
                    f"({motor.key}); each motor digit must be 0, 1 or 2",
                    text=text,
                    position=index + 1,
                )
            drives.append(Drive(char))
        if text[-1] != TERMINATOR:
            raise ProtocolError(
                f"motor code {text!r}: bad character {text[-1]!r} at position {CODE_LENGTH}; "
                f"a code ends with '{TERMINATOR}'",
                text=text,
                position=CODE_LENGTH,
            )
        return cls(tuple(drives))  # type: ignore[arg-type]

    @classmethod
    def from_drives(cls, drives: Mapping[Motor | str, Drive | str | int]) -> MotorCode:
        """Build a code from named drives; motors not named stop."""
        values = [Drive.STOP] * len(MOTORS)
        for motor, drive in drives.items():
            m = motor if isinstance(motor, Motor) else Motor.from_key(motor)
            values[m] = drive if isinstance(drive, Drive) else Drive.parse(drive)
        return cls(tuple(values))  # type: ignore[arg-type]

    @classmethod
    def stop(cls) -> MotorCode:
        return STOP

    def __getitem__(self, motor: Motor | str) -> Drive:
        m = motor if isinstance(motor, Motor) else Motor.from_key(motor)
        return self.drives[m]

    def replace(self, **drives: Drive | str | int) -> MotorCode:
        """A copy with some motors changed: ``code.replace(left_wheel="forward")``."""
        values = list(self.drives)
        for key, drive in drives.items():
            values[Motor.from_key(key)] = drive if isinstance(drive, Drive) else Drive.parse(drive)
        return MotorCode(tuple(values))  # type: ignore[arg-type]

    @property
    def is_stop(self) -> bool:
        return all(d is Drive.STOP for d in self.drives)

    def as_dict(self) -> dict[str, str]:
        """``{"camera_lift": "stop", ...}`` for JSON and logs."""
        return {m.key: self.drives[m].key for m in MOTORS}

    def __str__(self) -> str:
        return "".join(d.value for d in self.drives) + TERMINATOR

    def __bytes__(self) -> bytes:
        return str(self).encode("ascii")

    def __repr__(self) -> str:
        return f"MotorCode({str(self)!r})"


STOP = MotorCode((Drive.STOP,) * len(MOTORS))  # type: ignore[arg-type]
