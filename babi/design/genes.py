"""What the ten genes mean (thesis 5.3, Fig. 47), and the body motion p7..p10 make.

Every gene is an integer from 0 to 10 (the thesis gives p7..p10 as 10-level scores; the face
genes use the same scale so one editor and one distance serve all ten). 5 is neutral for the
face genes.

====  ==============  ===========================================================
gene  name            meaning (0 -> 10)
====  ==============  ===========================================================
p1    eye_open        eyelids: closed slit -> wide open round eyes
p2    eye_tilt        outer eye corners: drooping (sad) -> lifted (cheerful)
p3    brow_height     eyebrows: pulled down onto the eyes -> raised high
p4    brow_slant      inner brow ends: raised (worried) -> pulled down (angry V)
p5    mouth_curve     mouth corners: down (frown) -> up (smile)
p6    mouth_open      lips: closed line -> wide open
p7    lower_speed     lower joint speed: slow pulses -> continuous drive
p8    lower_angle     lower joint swing: none -> large
p9    upper_speed     upper joint speed
p10   upper_angle     upper joint swing
====  ==============  ===========================================================

The chip knows only stop/forward/reverse per motor, so speed and angle become timing: a joint
is driven in pulses of `PULSE_PERIOD_MS`, on for a duty cycle set by its speed gene, until its
total on-time, set by the angle gene, is spent; it holds for `TURN_HOLD_MS`, then is driven the
other way, back into the end stop it started from: for the same on-time plus a margin
(`homing_on_ms`), so that late or early codes (an event loop under load, a radio link) cannot
leave it short of the stop. Repeated motions then never drift, as long as they start at the
stop, which is why the daemon plays them only in the open form. Both joints move at once (one
track each). The swing goes from the open stance towards closing (lower joint forward, upper joint
reverse, the directions of the close motion, thesis Fig. 36), because the robot emotes when it
is open and its joints stand at their opening end stops then. A full swing (angle 10) spends
half of the on-time the thesis' open/close motions use for the whole fold (upper 900 ms,
lower 1000 ms, Figs. 35-36), so the body nods but never folds shut.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from babi.design.de import Bounds
from babi.errors import DesignError
from babi.motions import Motion, Step, Track
from babi.protocol import STOP, Drive, Motor, MotorCode

GENE_MIN = 0
GENE_MAX = 10
NEUTRAL = 5


@dataclass(frozen=True, slots=True)
class GeneSpec:
    key: str
    meaning: str


GENES: tuple[GeneSpec, ...] = (
    GeneSpec("eye_open", "eyelids: closed slit (0) to wide open (10)"),
    GeneSpec("eye_tilt", "outer eye corners: drooping (0) to lifted (10)"),
    GeneSpec("brow_height", "eyebrows: pulled down (0) to raised high (10)"),
    GeneSpec("brow_slant", "inner brow ends: raised, worried (0) to pulled down, angry (10)"),
    GeneSpec("mouth_curve", "mouth corners: frown (0) to smile (10)"),
    GeneSpec("mouth_open", "lips: closed (0) to wide open (10)"),
    GeneSpec("lower_speed", "lower joint speed: slow pulses (0) to continuous (10)"),
    GeneSpec("lower_angle", "lower joint swing: none (0) to large (10)"),
    GeneSpec("upper_speed", "upper joint speed: slow pulses (0) to continuous (10)"),
    GeneSpec("upper_angle", "upper joint swing: none (0) to large (10)"),
)
DIMENSIONS = len(GENES)
GENE_BOUNDS = Bounds.uniform(DIMENSIONS, GENE_MIN, GENE_MAX)

PULSE_PERIOD_MS = 200
MIN_DUTY = 0.2
TURN_HOLD_MS = 200
HOME_MARGIN = 0.25
HOME_EXTRA_MS = 100


@dataclass(frozen=True, slots=True)
class Genes:
    """A chromosome as the person sees it: ten integers 0..10."""

    values: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.values) != DIMENSIONS:
            raise DesignError(f"a design has {DIMENSIONS} genes p1..p{DIMENSIONS}, got {len(self.values)}")
        for i, v in enumerate(self.values):
            if isinstance(v, bool) or not isinstance(v, int) or not GENE_MIN <= v <= GENE_MAX:
                raise DesignError(
                    f"gene p{i + 1} ({GENES[i].key}) must be a whole number {GENE_MIN}..{GENE_MAX}, got {v!r}"
                )

    @classmethod
    def of(cls, values: Sequence[int | float]) -> Genes:
        """From ints, or from whole-valued numbers (JSON, CLI); anything else is an error."""
        out: list[int] = []
        for i, v in enumerate(values):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or float(v) != int(v):
                raise DesignError(f"gene p{i + 1} must be a whole number {GENE_MIN}..{GENE_MAX}, got {v!r}")
            out.append(int(v))
        return cls(tuple(out))

    @classmethod
    def trusted(cls, values: tuple[int, ...]) -> Genes:
        """Without the checks, for values made in range by rounding and clipping (hot loops)."""
        genes = object.__new__(cls)
        object.__setattr__(genes, "values", values)
        return genes

    @classmethod
    def parse(cls, text: str) -> Genes:
        """``"5,5,5,5,8,3,2,4,2,4"`` (commas or spaces)."""
        parts = text.replace(",", " ").split()
        try:
            return cls.of([int(p) for p in parts])
        except ValueError:
            raise DesignError(f"genes must be {DIMENSIONS} whole numbers separated by commas, got {text!r}") from None

    @classmethod
    def neutral(cls) -> Genes:
        return cls((NEUTRAL,) * 6 + (0,) * 4)

    def __getitem__(self, key: int | str) -> int:
        """``genes[0]`` is p1; ``genes["mouth_curve"]`` by name."""
        if isinstance(key, str):
            for i, spec in enumerate(GENES):
                if spec.key == key:
                    return self.values[i]
            raise DesignError(f"no gene named {key!r} (genes: {', '.join(g.key for g in GENES)})")
        return self.values[key]

    def as_dict(self) -> dict[str, int]:
        return {spec.key: v for spec, v in zip(GENES, self.values, strict=True)}

    def __str__(self) -> str:
        return ",".join(str(v) for v in self.values)


@dataclass(frozen=True, slots=True)
class JointSwing:
    """How one joint's speed and angle genes become drive pulses."""

    motor: Motor
    out: Drive
    full_swing_on_ms: int

    @property
    def back(self) -> Drive:
        return Drive.REVERSE if self.out is Drive.FORWARD else Drive.FORWARD


LOWER_SWING = JointSwing(Motor.LOWER_JOINT, Drive.FORWARD, 500)
UPPER_SWING = JointSwing(Motor.UPPER_JOINT, Drive.REVERSE, 450)


def duty_cycle(speed: int) -> float:
    """Speed 0 drives 20% of each pulse period, speed 10 drives all of it (continuous)."""
    return MIN_DUTY + (1.0 - MIN_DUTY) * speed / GENE_MAX


def on_time_ms(angle: int, swing: JointSwing) -> int:
    return round(swing.full_swing_on_ms * angle / GENE_MAX)


def homing_on_ms(out_on_ms: int) -> int:
    """On-time of the way back: the way out plus a margin that ends against the end stop."""
    return round(out_on_ms * (1.0 + HOME_MARGIN)) + HOME_EXTRA_MS if out_on_ms > 0 else 0


def pulse_steps(drive: Drive, motor: Motor, on_total_ms: int, speed: int) -> list[Step]:
    """Pulses of `drive` on `motor` until `on_total_ms` of on-time is spent."""
    on_per_period = max(1, round(PULSE_PERIOD_MS * duty_cycle(speed)))
    off_per_period = PULSE_PERIOD_MS - on_per_period
    moving = MotorCode.from_drives({motor: drive})
    if off_per_period <= 0:
        return [Step(moving, on_total_ms)] if on_total_ms > 0 else []
    steps: list[Step] = []
    left = on_total_ms
    while left > 0:
        on = min(on_per_period, left)
        steps.append(Step(moving, on))
        left -= on
        if left > 0:
            steps.append(Step(STOP, off_per_period))
    return steps


def joint_track(swing: JointSwing, speed: int, angle: int) -> Track | None:
    on_total = on_time_ms(angle, swing)
    if on_total <= 0:
        return None
    steps = [
        *pulse_steps(swing.out, swing.motor, on_total, speed),
        Step(STOP, TURN_HOLD_MS),
        *pulse_steps(swing.back, swing.motor, homing_on_ms(on_total), speed),
    ]
    return Track(name=swing.motor.key, motors=frozenset({swing.motor}), steps=tuple(steps))


def motion_from_genes(genes: Genes, name: str = "design", *, description: str = "") -> Motion:
    """The body motion of p7..p10: both joints swing out and back at once (see module doc)."""
    tracks = [
        t
        for t in (
            joint_track(LOWER_SWING, genes["lower_speed"], genes["lower_angle"]),
            joint_track(UPPER_SWING, genes["upper_speed"], genes["upper_angle"]),
        )
        if t is not None
    ]
    if not tracks:
        tracks = [Track(name="still", motors=frozenset({Motor.LOWER_JOINT}), steps=(Step(STOP, PULSE_PERIOD_MS),))]
    text = description or f"designed motion p7..p10 = {genes.values[6:]}"
    return Motion(name=name, tracks=tuple(tracks), description=text, source="babi.design")
