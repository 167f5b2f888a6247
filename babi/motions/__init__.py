"""Motions as data: tracks of (drives, hold) steps, loaded from TOML (thesis Figs. 35-40).

A motion is one or more tracks that start together. Each motor track claims some motors and
drives only those; the scheduler merges the tracks into one stream of codes. An audio track
plays a sound file in sync. Loading validates everything, and each error names the file, the
motion, the step and the field, because motion files are written by hand.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from babi.errors import MotionLoadError, ProtocolError, UnknownMotionError
from babi.protocol import MOTORS, STOP, Drive, Motor, MotorCode

STEP_FIELDS = {"code", "ms", *(m.key for m in MOTORS)}
TRACK_FIELDS = {"name", "motors", "steps", "audio"}
MOTION_FIELDS = {"description", "tracks"}
MAX_HOLD_MS = 10 * 60 * 1000


@dataclass(frozen=True, slots=True)
class Step:
    """Hold `code` (only the track's claimed motors count) for `ms` milliseconds."""

    code: MotorCode
    ms: int


@dataclass(frozen=True, slots=True)
class Track:
    name: str
    motors: frozenset[Motor] = frozenset()
    steps: tuple[Step, ...] = ()
    audio: Path | None = None

    @property
    def duration_ms(self) -> int:
        return sum(step.ms for step in self.steps)


@dataclass(frozen=True, slots=True)
class Motion:
    name: str
    tracks: tuple[Track, ...]
    description: str = ""
    source: str = "<code>"

    @property
    def motor_tracks(self) -> tuple[Track, ...]:
        return tuple(t for t in self.tracks if t.audio is None)

    @property
    def audio_tracks(self) -> tuple[Track, ...]:
        return tuple(t for t in self.tracks if t.audio is not None)

    @property
    def duration_ms(self) -> int:
        """When the last motor track ends; audio tracks are cut (stopped) then."""
        return max((t.duration_ms for t in self.motor_tracks), default=0)

    def timeline(self) -> list[tuple[int, MotorCode]]:
        """The merged code stream: (ms from start, code) at every change, ending with the stop.

        Consecutive equal codes are folded into one, so only changes reach the wire; the last
        entry is always `STOP` at the motion's end.
        """
        boundaries: dict[int, None] = {}
        for track in self.motor_tracks:
            t = 0
            for step in track.steps:
                boundaries[t] = None
                t += step.ms
            boundaries[t] = None
        end = self.duration_ms
        changes: list[tuple[int, MotorCode]] = []
        last: MotorCode | None = None
        for t in sorted(b for b in boundaries if b < end):
            code = self.code_at(t)
            if code != last:
                changes.append((t, code))
                last = code
        if last is None or not last.is_stop:
            changes.append((end, STOP))
        return changes

    def code_at(self, t_ms: int) -> MotorCode:
        """The merged drives at `t_ms` from the start (stop after a track's end)."""
        drives = [Drive.STOP] * len(MOTORS)
        for track in self.motor_tracks:
            step = _step_at(track, t_ms)
            if step is None:
                continue
            for motor in track.motors:
                drives[motor] = step.code.drives[motor]
        return MotorCode(tuple(drives))  # type: ignore[arg-type]

    @classmethod
    def from_codes(cls, name: str, steps: Iterable[tuple[MotorCode | str, int]], *, description: str = "") -> Motion:
        """A one-track motion of whole codes, for code that builds motions (the design tool)."""
        built = tuple(
            Step(code if isinstance(code, MotorCode) else MotorCode.parse(code), int(ms)) for code, ms in steps
        )
        track = Track(name="body", motors=frozenset(MOTORS), steps=built)
        return cls(name=name, tracks=(track,), description=description)


def _step_at(track: Track, t_ms: int) -> Step | None:
    t = 0
    for step in track.steps:
        if t <= t_ms < t + step.ms:
            return step
        t += step.ms
    return None


@dataclass
class MotionLibrary(Mapping[str, Motion]):
    """Motions by name; later sources override earlier ones (package < plugins < config)."""

    _motions: dict[str, Motion] = field(default_factory=dict)

    def __getitem__(self, name: str) -> Motion:
        key = normalize_name(name)
        try:
            return self._motions[key]
        except KeyError:
            known = ", ".join(sorted(self._motions)) or "none"
            raise UnknownMotionError(f"no motion named {name!r} (known: {known})") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._motions)

    def __len__(self) -> int:
        return len(self._motions)

    def add(self, motion: Motion) -> None:
        self._motions[normalize_name(motion.name)] = motion

    def load_file(self, path: str | Path) -> list[Motion]:
        motions = load_motion_file(path)
        for motion in motions:
            self.add(motion)
        return motions

    def load_text(self, text: str, *, source: str, base_dir: Path | None = None) -> list[Motion]:
        motions = parse_motions(text, source=source, base_dir=base_dir)
        for motion in motions:
            self.add(motion)
        return motions

    @classmethod
    def builtin(cls) -> MotionLibrary:
        library = cls()
        library.load_file(builtin_library_path())
        return library


def normalize_name(name: str) -> str:
    """``"Come on"`` and ``"come-on"`` both name ``come_on``."""
    return "_".join(name.strip().lower().replace("-", " ").split())


def builtin_library_path() -> Path:
    return Path(str(resources.files("babi.motions").joinpath("library.toml")))


def load_motion_file(path: str | Path) -> list[Motion]:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MotionLoadError(f"{path}: cannot read motion file: {exc.strerror or exc}") from None
    return parse_motions(text, source=str(path), base_dir=path.parent)


def parse_motions(text: str, *, source: str, base_dir: Path | None = None) -> list[Motion]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MotionLoadError(f"{source}: not valid TOML: {exc}") from None
    unknown = set(data) - {"motions"}
    if unknown:
        raise MotionLoadError(f"{source}: unknown top-level key(s) {sorted(unknown)}; motions go under [motions.NAME]")
    table = data.get("motions", {})
    if not isinstance(table, dict):
        raise MotionLoadError(f"{source}: 'motions' must be a table of motions")
    return [parse_motion(name, body, source=source, base_dir=base_dir) for name, body in table.items()]


def parse_motion(name: str, body: Any, *, source: str = "<code>", base_dir: Path | None = None) -> Motion:
    where = f"{source}: motion {name!r}"
    if not isinstance(body, dict):
        raise MotionLoadError(f"{where}: must be a table with 'tracks'")
    _no_unknown(body, MOTION_FIELDS, where)
    description = body.get("description", "")
    if not isinstance(description, str):
        raise MotionLoadError(f"{where}: field 'description' must be a string")
    raw_tracks = body.get("tracks")
    if not isinstance(raw_tracks, list) or not raw_tracks:
        raise MotionLoadError(
            f"{where}: field 'tracks' must be a non-empty array of tables ([[motions.{name}.tracks]])"
        )
    tracks = tuple(_parse_track(index, raw, where=where, base_dir=base_dir) for index, raw in enumerate(raw_tracks))
    claimed: dict[Motor, str] = {}
    for track in tracks:
        for motor in sorted(track.motors):
            if motor in claimed:
                raise MotionLoadError(
                    f"{where}: tracks {claimed[motor]!r} and {track.name!r} both claim motor "
                    f"{motor.key}; each motor belongs to one track"
                )
            claimed[motor] = track.name
    if not any(t.steps for t in tracks):
        raise MotionLoadError(f"{where}: has no motor track with steps")
    return Motion(name=normalize_name(name), tracks=tracks, description=description, source=source)


def _parse_track(index: int, raw: Any, *, where: str, base_dir: Path | None) -> Track:
    label = f"{where}, track {index + 1}"
    if not isinstance(raw, dict):
        raise MotionLoadError(f"{label}: must be a table")
    _no_unknown(raw, TRACK_FIELDS, label)
    name = raw.get("name", f"track{index + 1}")
    if not isinstance(name, str):
        raise MotionLoadError(f"{label}: field 'name' must be a string")
    label = f"{where}, track {name!r}"
    if "audio" in raw:
        if "steps" in raw or "motors" in raw:
            raise MotionLoadError(f"{label}: an audio track has only 'audio' (and 'name'), no steps or motors")
        audio = raw["audio"]
        if not isinstance(audio, str) or not audio:
            raise MotionLoadError(f"{label}: field 'audio' must be a file path")
        path = Path(audio)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise MotionLoadError(f"{label}: field 'audio': no such file {str(path)!r}")
        return Track(name=name, audio=path)

    declared: frozenset[Motor] | None = None
    if "motors" in raw:
        motors = raw["motors"]
        if not isinstance(motors, list) or not motors or not all(isinstance(m, str) for m in motors):
            raise MotionLoadError(f"{label}: field 'motors' must be a non-empty list of motor names")
        try:
            declared = frozenset(Motor.from_key(m) for m in motors)
        except ProtocolError as exc:
            raise MotionLoadError(f"{label}: field 'motors': {exc}") from None

    raw_steps = raw.get("steps")
    if not isinstance(raw_steps, list) or not raw_steps:
        raise MotionLoadError(f"{label}: field 'steps' must be a non-empty array of {{ code = ..., ms = ... }} tables")
    steps: list[Step] = []
    touched: set[Motor] = set()
    for number, raw_step in enumerate(raw_steps, start=1):
        step, named = _parse_step(raw_step, label=f"{label}, step {number}")
        steps.append(step)
        touched |= named
    if declared is None:
        claimed = frozenset(touched)
        if not claimed:
            raise MotionLoadError(f"{label}: claims no motor; name the motors (field 'motors') or use codes")
    else:
        claimed = declared
        for number, step in enumerate(steps, start=1):
            for motor in MOTORS:
                if motor not in claimed and step.code.drives[motor] is not Drive.STOP:
                    raise MotionLoadError(
                        f"{label}, step {number}: field '{motor.key}': the track does not claim "
                        f"this motor (motors = {sorted(m.key for m in claimed)})"
                    )
    return Track(name=name, motors=claimed, steps=tuple(steps))


def _parse_step(raw: Any, *, label: str) -> tuple[Step, set[Motor]]:
    if not isinstance(raw, dict):
        raise MotionLoadError(f'{label}: must be a table like {{ code = "00002+", ms = 300 }}')
    _no_unknown(raw, STEP_FIELDS, label)
    ms = raw.get("ms")
    if isinstance(ms, bool) or not isinstance(ms, int):
        raise MotionLoadError(f"{label}: field 'ms' must be a whole number of milliseconds, got {ms!r}")
    if not 0 < ms <= MAX_HOLD_MS:
        raise MotionLoadError(f"{label}: field 'ms' must be between 1 and {MAX_HOLD_MS}, got {ms}")
    named = [m for m in MOTORS if m.key in raw]
    if "code" in raw:
        if named:
            raise MotionLoadError(
                f"{label}: field 'code' cannot be combined with motor fields ({', '.join(m.key for m in named)})"
            )
        if not isinstance(raw["code"], str):
            raise MotionLoadError(f"{label}: field 'code' must be a string like \"00002+\"")
        try:
            code = MotorCode.parse(raw["code"])
        except ProtocolError as exc:
            raise MotionLoadError(f"{label}: field 'code': {exc}") from None
        return Step(code, ms), set(MOTORS)
    drives: dict[Motor | str, Drive | str | int] = {}
    for motor in named:
        try:
            drives[motor] = Drive.parse(raw[motor.key])
        except ProtocolError as exc:
            raise MotionLoadError(f"{label}: field '{motor.key}': {exc}") from None
    return Step(MotorCode.from_drives(drives), ms), set(named)


def _no_unknown(table: dict[str, Any], allowed: set[str], label: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise MotionLoadError(f"{label}: unknown field(s) {unknown} (allowed: {sorted(allowed)})")
