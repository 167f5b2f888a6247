"""BaBi's body: a top-down pymunk chassis plus three motor-driven states with end stops.

Top view (thesis 3.2.1-3.2.2): two driven front wheels and a free rear caster under a
83.2 x 160 mm, 200 g chassis (thesis 6.1). Each wheel is a `PivotJoint` from a kinematic
"control" body to the chassis with ``max_bias = 0`` (a velocity constraint only) and
``max_force`` = the wheel's grip, the tank-demo technique: every step the control body is
put on the wheel and given the velocity the wheel would roll at, so the constraint pulls
the chassis along until the force needed exceeds the grip, and then the wheel slips.

The hinges (lower, upper) and the camera lift are integrators with end stops (thesis 3.2.3,
3.2.4): their motors only ever run at one speed, forwards or backwards, for a held time,
so an angle that moves at a fixed rate between two stops is all the open/close figures
need; a side-view rigid-body model would add nothing the thesis measured.

Units: pymunk works in millimetres, kilograms and seconds (so forces are in mN); the
public properties are in metres and degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pymunk

from babi.protocol import STOP, Drive, Motor, MotorCode

GRAVITY_MM_S2 = 9810.0

_SIGN = {Drive.STOP: 0, Drive.FORWARD: 1, Drive.REVERSE: -1}


@dataclass(frozen=True, slots=True)
class JointSpec:
    """A motor-driven state that moves at `rate` per second between two end stops.

    `opening` is the drive that moves it towards `maximum` (the open end); on the lower
    joint that is the motor's reverse rotation, which is how Fig. 35 opens it.
    """

    minimum: float
    maximum: float
    rate: float
    opening: Drive = Drive.FORWARD
    start: float | None = None

    def __post_init__(self) -> None:
        if not self.minimum < self.maximum or self.rate <= 0:
            raise ValueError(f"joint needs minimum < maximum and rate > 0, got {self}")


@dataclass(frozen=True, slots=True)
class BodyParams:
    """Dimensions and calibration; every default is derived in docs/emulator.md."""

    width_mm: float = 83.2
    length_mm: float = 160.0
    mass_kg: float = 0.2
    wheel_speed_mps: float = 0.2
    """Rolling speed of a wheel whose motor runs (thesis 6.1: top speed about 0.2 m/s)."""
    track_mm: float = 70.0
    axle_offset_mm: float = 50.0
    """Front axle ahead of the chassis centre; the caster sits as far behind."""
    caster_offset_mm: float = 60.0
    wheel_grip_mu: float = 0.8
    front_load_share: float = 0.8
    caster_rolling_mu: float = 0.05
    positive_rotation_rolls_backward: bool = True
    """Drive ``2`` on a wheel rolls the body away from its face, ``1`` towards it.

    Fig. 37 ("come on": left wheel ``1`` then right wheel ``1``) must bring the robot
    towards the speaker it faces; with one wheel at a time the net motion is always along
    the drive's own direction, so ``1`` has to be the face-ward direction.
    """
    closed_height_mm: float = 36.0
    head_rise_mm: float = 104.0
    leg_length_mm: float = 60.0
    upper_joint: JointSpec = JointSpec(0.0, 90.0, 100.0, Drive.FORWARD)
    lower_joint: JointSpec = JointSpec(0.0, 30.0, 30.0, Drive.REVERSE)
    camera_lift: JointSpec = JointSpec(0.0, 1.0, 1.25, Drive.FORWARD)

    def height_mm(self, upper_deg: float, lower_deg: float) -> float:
        """Overall height: the box, the head standing up on the upper joint, the legs
        swinging down on the lower joint (closed 36 mm, open 170 mm, thesis 6.1)."""
        return (
            self.closed_height_mm
            + self.head_rise_mm * math.sin(math.radians(upper_deg))
            + self.leg_length_mm * math.sin(math.radians(lower_deg))
        )


@dataclass(slots=True)
class JointState:
    spec: JointSpec
    value: float = field(default=math.nan)
    drive: Drive = Drive.STOP

    def __post_init__(self) -> None:
        if math.isnan(self.value):
            self.value = self.spec.minimum if self.spec.start is None else self.spec.start

    def advance(self, dt: float) -> None:
        if self.drive is Drive.STOP:
            return
        spec = self.spec
        direction = 1.0 if self.drive is spec.opening else -1.0
        value = self.value + direction * spec.rate * dt
        # Snap to a stop within float noise, so a hold of exactly the travel time ends
        # exactly at the stop however the hold was cut into physics steps.
        tolerance = 1e-9 * (spec.maximum - spec.minimum)
        if value >= spec.maximum - tolerance:
            value = spec.maximum
        elif value <= spec.minimum + tolerance:
            value = spec.minimum
        self.value = value

    @property
    def at_stop(self) -> bool:
        return self.value in (self.spec.minimum, self.spec.maximum)


def _mean_radius(length: float, width: float, n: int = 24) -> float:
    """Mean distance from the centre of a uniform rectangle: the lever arm of its ground
    friction when it turns."""
    total = 0.0
    for i in range(n):
        x = ((i + 0.5) / n - 0.5) * length
        for j in range(n):
            y = ((j + 0.5) / n - 0.5) * width
            total += math.hypot(x, y)
    return total / (n * n)


class PushBox:
    """A free box on the floor held by Coulomb friction, for the pushing figure (6.1, Fig. 57)."""

    def __init__(
        self,
        space: pymunk.Space,
        *,
        x_m: float,
        y_m: float,
        heading_deg: float,
        length_mm: float,
        width_mm: float,
        mass_kg: float,
        ground_mu: float,
    ) -> None:
        self.body = pymunk.Body(mass_kg, pymunk.moment_for_box(mass_kg, (length_mm, width_mm)))
        self.body.position = (x_m * 1000.0, y_m * 1000.0)
        self.body.angle = math.radians(heading_deg)
        self.shape = pymunk.Poly.create_box(self.body, (length_mm, width_mm))
        self.shape.friction = 0.5
        self.size_mm = (length_mm, width_mm)
        self.mass_kg = mass_kg
        self._ground = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._ground.position = self.body.position
        friction = ground_mu * mass_kg * GRAVITY_MM_S2
        slide = pymunk.PivotJoint(self._ground, self.body, (0, 0), (0, 0))
        slide.max_bias = 0
        slide.max_force = friction
        turn = pymunk.GearJoint(self._ground, self.body, 0.0, 1.0)
        turn.max_bias = 0
        turn.max_force = friction * _mean_radius(length_mm, width_mm)
        space.add(self.body, self.shape, self._ground, slide, turn)

    @property
    def x_m(self) -> float:
        return self.body.position.x / 1000.0

    @property
    def y_m(self) -> float:
        return self.body.position.y / 1000.0

    @property
    def heading_deg(self) -> float:
        return math.degrees(self.body.angle)

    def state(self) -> dict[str, float]:
        return {"x_m": self.x_m, "y_m": self.y_m, "heading_deg": _wrap_deg(self.heading_deg)}


def _wrap_deg(angle: float) -> float:
    wrapped = math.fmod(angle + 180.0, 360.0)
    if wrapped < 0:
        wrapped += 360.0
    return wrapped - 180.0


class Body:
    """The robot: chassis, wheels, caster, joints and camera, driven by a `MotorCode`.

    The pose reported is that of the front-axle midpoint, the point a differential drive
    turns about, so a spin in place keeps ``x_m, y_m`` still. Heading 0 looks along +x
    (the face's direction); angles grow anticlockwise seen from above.
    """

    def __init__(self, params: BodyParams | None = None) -> None:
        self.params = p = params or BodyParams()
        self.space = pymunk.Space()
        self.space.gravity = (0, 0)
        self.chassis = pymunk.Body(p.mass_kg, pymunk.moment_for_box(p.mass_kg, (p.length_mm, p.width_mm)))
        self.chassis.position = (-p.axle_offset_mm, 0.0)
        self.shape = pymunk.Poly.create_box(self.chassis, (p.length_mm, p.width_mm))
        self.shape.friction = 0.5
        self.space.add(self.chassis, self.shape)

        weight = p.mass_kg * GRAVITY_MM_S2
        wheel_grip = p.wheel_grip_mu * weight * p.front_load_share / 2
        caster_drag = p.caster_rolling_mu * weight * (1 - p.front_load_share)
        half_track = p.track_mm / 2
        self._anchors = (
            (p.axle_offset_mm, half_track),
            (p.axle_offset_mm, -half_track),
            (-p.caster_offset_mm, 0.0),
        )
        self._controls: list[pymunk.Body] = []
        for anchor, grip in zip(self._anchors, (wheel_grip, wheel_grip, caster_drag), strict=False):
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = self.chassis.local_to_world(anchor)
            joint = pymunk.PivotJoint(control, self.chassis, (0, 0), anchor)
            joint.max_bias = 0
            joint.max_force = grip
            self.space.add(control, joint)
            self._controls.append(control)

        self.upper_joint = JointState(p.upper_joint)
        self.lower_joint = JointState(p.lower_joint)
        self.camera = JointState(p.camera_lift)
        self.boxes: list[PushBox] = []
        self._wheel_sign = -1.0 if p.positive_rotation_rolls_backward else 1.0
        self._wheel_speeds = (0.0, 0.0)
        self._joints_moving = False
        self.drives: MotorCode = STOP

    def set_drives(self, code: MotorCode) -> None:
        self.drives = code
        self.camera.drive = code[Motor.CAMERA_LIFT]
        self.lower_joint.drive = code[Motor.LOWER_JOINT]
        self.upper_joint.drive = code[Motor.UPPER_JOINT]
        speed = self.params.wheel_speed_mps * 1000.0 * self._wheel_sign
        self._wheel_speeds = (
            speed * _SIGN[code[Motor.LEFT_WHEEL]],
            speed * _SIGN[code[Motor.RIGHT_WHEEL]],
        )
        for control, wheel_speed in zip(self._controls, self._wheel_speeds, strict=False):
            if wheel_speed == 0.0:
                control.velocity = (0, 0)
        self._joints_moving = any(
            code[m] is not Drive.STOP for m in (Motor.CAMERA_LIFT, Motor.LOWER_JOINT, Motor.UPPER_JOINT)
        )

    def add_box(
        self,
        *,
        x_m: float,
        y_m: float,
        heading_deg: float = 0.0,
        length_mm: float | None = None,
        width_mm: float | None = None,
        mass_kg: float | None = None,
        ground_mu: float = 0.4,
    ) -> PushBox:
        """Put a free box on the floor; defaults are the robot's own footprint and mass."""
        p = self.params
        box = PushBox(
            self.space,
            x_m=x_m,
            y_m=y_m,
            heading_deg=heading_deg,
            length_mm=p.length_mm if length_mm is None else length_mm,
            width_mm=p.width_mm if width_mm is None else width_mm,
            mass_kg=p.mass_kg if mass_kg is None else mass_kg,
            ground_mu=ground_mu,
        )
        self.boxes.append(box)
        return box

    def _at_rest(self) -> bool:
        if self._wheel_speeds != (0.0, 0.0):
            return False
        for body in (self.chassis, *(b.body for b in self.boxes)):
            if body.velocity.length_squared > 1e-12 or abs(body.angular_velocity) > 1e-12:
                return False
        return True

    def step(self, dt: float) -> None:
        """Advance by `dt` seconds with the current drives."""
        if dt <= 0:
            return
        if self._joints_moving:
            self.upper_joint.advance(dt)
            self.lower_joint.advance(dt)
            self.camera.advance(dt)
        left, right = self._wheel_speeds
        if left == 0.0 and right == 0.0:
            if self._at_rest():
                return
        else:
            # Only the control bodies' velocities matter: with max_bias = 0 the joints
            # never correct position error, so the control bodies need not follow.
            c, s = self.chassis.rotation_vector
            self._controls[0].velocity = (c * left, s * left)
            self._controls[1].velocity = (c * right, s * right)
        self.space.step(dt)
        if left == 0.0 and right == 0.0:
            for body in (self.chassis, *(b.body for b in self.boxes)):
                if body.velocity.length_squared < 1e-6 and abs(body.angular_velocity) < 1e-8:
                    body.velocity = (0, 0)
                    body.angular_velocity = 0

    # --- pose -----------------------------------------------------------------------

    @property
    def axle_world_mm(self) -> pymunk.Vec2d:
        return self.chassis.local_to_world(self._anchors[0]).interpolate_to(
            self.chassis.local_to_world(self._anchors[1]), 0.5
        )

    @property
    def x_m(self) -> float:
        return self.axle_world_mm.x / 1000.0

    @property
    def y_m(self) -> float:
        return self.axle_world_mm.y / 1000.0

    @property
    def yaw_deg(self) -> float:
        """Heading without wrapping: counts whole turns, which a spin test needs."""
        return math.degrees(self.chassis.angle)

    @property
    def heading_deg(self) -> float:
        return _wrap_deg(self.yaw_deg)

    @property
    def speed_mps(self) -> float:
        axle = self.chassis.velocity_at_local_point((self.params.axle_offset_mm, 0.0))
        return axle.dot(self.chassis.rotation_vector) / 1000.0

    @property
    def height_mm(self) -> float:
        return self.params.height_mm(self.upper_joint.value, self.lower_joint.value)

    @property
    def form(self) -> str:
        """``closed``, ``open`` or ``transforming``, from the joints' end stops."""
        joints = (self.upper_joint, self.lower_joint)
        if all(j.value == j.spec.minimum for j in joints):
            return "closed"
        if all(j.value == j.spec.maximum for j in joints):
            return "open"
        return "transforming"

    def outline_m(self) -> list[tuple[float, float]]:
        """Chassis corners in world metres, for drawing."""
        return [
            (v.x / 1000.0, v.y / 1000.0) for v in (self.chassis.local_to_world(c) for c in self.shape.get_vertices())
        ]

    def wheel_points_m(self) -> list[tuple[float, float]]:
        """Left wheel, right wheel, caster contact points in world metres."""
        return [(v.x / 1000.0, v.y / 1000.0) for v in (self.chassis.local_to_world(a) for a in self._anchors)]

    def state(self) -> dict[str, object]:
        state: dict[str, object] = {
            "x_m": self.x_m,
            "y_m": self.y_m,
            "heading_deg": self.heading_deg,
            "yaw_deg": self.yaw_deg,
            "speed_mps": self.speed_mps,
            "lower_joint_deg": self.lower_joint.value,
            "upper_joint_deg": self.upper_joint.value,
            "camera_lift": self.camera.value,
            "height_mm": self.height_mm,
            "form": self.form,
        }
        if self.boxes:
            state["boxes"] = [b.state() for b in self.boxes]
        return state
