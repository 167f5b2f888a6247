"""The body as a 3D wireframe of 32 lines and 122 vertices (thesis 5.5), posed, rotated, projected.

The thesis' design tool showed a rotatable wire model of the robot that moves its two joints.
This model is schematic, built from the measured box (thesis 6.1: 83.2 x 160 x 36 mm closed):
three stacked plates of 12 mm (base with the wheels, body, phone/head). The lower joint hinges
the body on the rear edge of the base; the upper joint hinges the phone on the far edge of the
body. Angles are in degrees from closed (0 = folded flat). Parts:

=====================  ========  =====
part                   vertices  lines
=====================  ========  =====
3 plates (boxes)       3 x 8     3 x 6
camera (box)           8         6
3 wheels (18-gons)     3 x 18    3
2 eyes (12-gons)       2 x 12    2
mouth (curve)          8         1
2 hinge axes           2 x 2     2
total                  122       32
=====================  ========  =====

A line is a polyline over vertex indices; a box is its two rectangles (closed loops) and its
four side edges. Coordinates: x across (width), y along the length, z up, millimetres.
Projection: rotate by yaw (about z) then pitch (about x), then a pinhole camera at `distance`
in front, `focal` scaling, into an SVG viewBox.

The face on the phone plate is the design's own (genes p1, p2, p5, p6, as in `face.py`): the
eyes' height follows p1 and their tilt p2, the mouth curve bends with p5 and narrows as p6
opens it; `design_pose` is the pose the design's motion swings to. So every design draws its
own figure. `babi/design/studio/static/wireframe.js` is this module in the browser; the
studio tests check that both give the same vertices.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from babi.design.genes import GENE_MAX, NEUTRAL, Genes, motion_from_genes
from babi.errors import DesignError
from babi.protocol import MotorCode

WIDTH = 83.2
LENGTH = 160.0
PLATE = 12.0
WHEEL_R = 9.0
CIRCLE_N = 18
EYE_N = 12
MOUTH_N = 8
EYE_X = 18.0
EYE_Y = 100.0
EYE_RX = 8.0
MOUTH_Y = 74.0
MOUTH_HALF = 22.0
NEUTRAL_FACE = (NEUTRAL,) * 6


@dataclass(frozen=True, slots=True)
class Wireframe:
    vertices: np.ndarray  # (N, 3)
    lines: tuple[tuple[int, ...], ...]

    @property
    def vertex_count(self) -> int:
        return len(self.vertices)

    @property
    def line_count(self) -> int:
        return len(self.lines)


class _Builder:
    def __init__(self) -> None:
        self.points: list[np.ndarray] = []
        self.lines: list[tuple[int, ...]] = []

    def add(self, pts: np.ndarray) -> list[int]:
        start = len(self.points)
        self.points.extend(np.asarray(pts, dtype=float))
        return list(range(start, start + len(pts)))

    def box(self, corners: np.ndarray) -> None:
        """`corners`: 8 points, bottom loop 0-3 then top loop 4-7."""
        i = self.add(corners)
        self.lines.append((i[0], i[1], i[2], i[3], i[0]))
        self.lines.append((i[4], i[5], i[6], i[7], i[4]))
        for k in range(4):
            self.lines.append((i[k], i[k + 4]))

    def loop(self, pts: np.ndarray, *, closed: bool = True) -> None:
        i = self.add(pts)
        self.lines.append(tuple(i + [i[0]]) if closed else tuple(i))


def _rot_x(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _plate_corners(length: float, thickness: float) -> np.ndarray:
    """A plate in its own frame: x centred, y from 0 to length, z from 0 to thickness."""
    w = WIDTH / 2
    bottom = [(-w, 0, 0), (w, 0, 0), (w, length, 0), (-w, length, 0)]
    top = [(x, y, thickness) for x, y, _ in bottom]
    return np.array(bottom + top, dtype=float)


def body_model(
    lower_deg: float = 0.0, upper_deg: float = 0.0, face: Genes | Sequence[float] | None = None
) -> Wireframe:
    """The wireframe posed at the given joint angles (degrees from closed), with `face`'s
    eyes and mouth (genes p1..p6, or all ten; neutral if None)."""
    for name, v in (("lower_deg", lower_deg), ("upper_deg", upper_deg)):
        if not math.isfinite(v):
            raise DesignError(f"wireframe pose: {name} must be a finite angle, got {v!r}")
    eye_open, eye_tilt, _, _, mouth_curve, mouth_open = _face_genes(face)
    b = _Builder()
    lift = WHEEL_R
    # Base plate, wheels under it: y runs front (0) to rear (LENGTH).
    base = _plate_corners(LENGTH, PLATE) + (0, 0, lift)
    b.box(base)
    t = np.linspace(0, 2 * math.pi, CIRCLE_N, endpoint=False)
    for wx, wy in ((-WIDTH / 2 - 2, 25.0), (WIDTH / 2 + 2, 25.0), (0.0, LENGTH - 20.0)):
        circle = np.stack([np.full_like(t, wx), wy + WHEEL_R * np.cos(t), WHEEL_R + WHEEL_R * np.sin(t)], axis=1)
        b.loop(circle)

    # Body plate: hinged at the rear top edge of the base (lower joint), rotating up about x.
    # Closed it lies on the base pointing to the front; the joint angle lifts its front end.
    lower_pivot = np.array([0.0, LENGTH, lift + PLATE])
    r_lower = _rot_x(-lower_deg)
    body_local = _plate_corners(LENGTH, PLATE) - (0, LENGTH, 0)  # y from -LENGTH to 0
    body = body_local @ r_lower.T + lower_pivot
    b.box(body)

    # Phone plate: hinged at the body's far (front) top edge (upper joint), folded back over
    # the body when closed; the upper angle unfolds it.
    upper_pivot_local = np.array([0.0, -LENGTH, PLATE])
    upper_pivot = upper_pivot_local @ r_lower.T + lower_pivot
    r_upper = r_lower @ _rot_x(upper_deg)
    phone_local = _plate_corners(LENGTH, PLATE) * (1, 1, -1)  # hangs from the hinge, y 0..LENGTH
    phone_local = phone_local + (0, 0, PLATE)
    phone = phone_local @ r_upper.T + upper_pivot
    b.box(phone)

    # Camera: a small box at the phone's far end, on its outer face.
    cam = _plate_corners(16.0, 8.0) * (0.25, 1, 1) + (0, LENGTH - 18.0, PLATE)
    b.box(cam @ r_upper.T + upper_pivot)

    # Face on the phone's screen side (its z = 0 face in the phone frame, facing out when open);
    # +y is up the face (the camera end). Eyes: p1 opens them, p2 lifts their outer corners.
    ry = 1.0 + 6.0 * eye_open / GENE_MAX
    tilt = math.radians((eye_tilt - NEUTRAL) * 4.0)
    ang = np.linspace(0, 2 * math.pi, EYE_N, endpoint=False)
    for side in (-1.0, 1.0):
        ex, ey = EYE_RX * np.cos(ang), ry * np.sin(ang)
        a = side * tilt  # the outer end (away from the middle) goes up
        x = side * EYE_X + ex * math.cos(a) - ey * math.sin(a)
        y = EYE_Y + ex * math.sin(a) + ey * math.cos(a)
        eye = np.stack([x, y, np.full_like(ang, -0.5)], axis=1)
        b.loop(eye @ r_upper.T + upper_pivot)
    # Mouth: p5 lifts the corners (smile) or drops them, p6 narrows it as it opens.
    half = MOUTH_HALF * (1.0 - 0.25 * mouth_open / GENE_MAX)
    bend = (mouth_curve - NEUTRAL) * 1.6
    u = np.linspace(-1.0, 1.0, MOUTH_N)
    mouth = np.stack([half * u, MOUTH_Y + bend * (u * u - 0.5), np.full_like(u, -0.5)], axis=1)
    b.loop(mouth @ r_upper.T + upper_pivot, closed=False)

    # Hinge axes across the width.
    for pivot in (lower_pivot, upper_pivot):
        b.loop(np.array([pivot - (WIDTH / 2 + 6, 0, 0), pivot + (WIDTH / 2 + 6, 0, 0)]), closed=False)

    return Wireframe(np.array(b.points), tuple(b.lines))


def project(
    model: Wireframe, *, yaw: float = 35.0, pitch: float = 20.0, distance: float = 600.0, focal: float = 600.0
) -> np.ndarray:
    """2D points (N, 2) of the model seen by a pinhole camera after yaw then pitch (degrees).

    The model is centred on its bounding box first so rotation turns it in place; screen y
    grows downwards (SVG).
    """
    v = model.vertices
    centre = (v.max(axis=0) + v.min(axis=0)) / 2
    rotated = (v - centre) @ _rot_z(yaw).T @ _rot_x(pitch).T
    # Camera looks along +y (into the scene) from -distance; screen x = x, screen up = z.
    depth = rotated[:, 1] + distance
    if np.any(depth <= 1e-6):
        raise DesignError(f"wireframe projection: camera distance {distance} is inside the model")
    scale = focal / depth
    return np.stack([rotated[:, 0] * scale, -rotated[:, 2] * scale], axis=1)


def _face_genes(face: Genes | Sequence[float] | None) -> tuple[float, ...]:
    if face is None:
        return tuple(float(v) for v in NEUTRAL_FACE)
    values = tuple(float(v) for v in (face.values if isinstance(face, Genes) else face))[:6]
    if len(values) != 6 or not all(math.isfinite(v) and 0 <= v <= GENE_MAX for v in values):
        raise DesignError(f"wireframe face: genes p1..p6 must be numbers 0..10, got {list(values)!r}")
    return values


def design_pose(genes: Genes) -> tuple[float, float]:
    """The pose the design's motion swings to (furthest from the open stance), for a still."""
    frames = pose_frames(motion_from_genes(genes).timeline())
    far = max(frames, key=lambda f: abs(f[1] - OPEN_POSE[0]) + abs(f[2] - OPEN_POSE[1]))
    return (far[1], far[2])


def wireframe_svg(
    lower_deg: float = 0.0,
    upper_deg: float = 0.0,
    *,
    face: Genes | Sequence[float] | None = None,
    yaw: float = 35.0,
    pitch: float = 20.0,
    size: int = 320,
    stroke: str = "#2b6cb0",
) -> str:
    model = body_model(lower_deg, upper_deg, face)
    pts = project(model, yaw=yaw, pitch=pitch)
    half = size / 2
    extent = 230.0  # mm-equivalent half-extent that fits the open body at any rotation
    k = half / extent
    screen = pts * k + half
    paths = []
    for line in model.lines:
        d = " ".join(f"{'M' if j == 0 else 'L'} {screen[i, 0]:.1f} {screen[i, 1]:.1f}" for j, i in enumerate(line))
        paths.append(f'<path d="{d}"/>')
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}" viewBox="0 0 {size} {size}">'
        f'<rect width="{size}" height="{size}" fill="#ffffff"/>'
        f'<g fill="none" stroke="{stroke}" stroke-width="1.4" stroke-linejoin="round" stroke-linecap="round">'
        f"{''.join(paths)}</g>"
        f'<text x="8" y="{size - 8}" font-family="sans-serif" font-size="11" fill="#555">'
        f"lower {lower_deg:.0f}\u00b0  upper {upper_deg:.0f}\u00b0  yaw {yaw:.0f}\u00b0  pitch {pitch:.0f}\u00b0</text></svg>\n"
    )


@dataclass(frozen=True, slots=True)
class PreviewJoint:
    """A joint for the preview: moves at `rate` deg/s between 0 and `maximum` (its open stop)."""

    motor_key: str
    maximum: float
    rate: float
    opening: str  # the drive key that moves it towards `maximum`


# The emulator's calibration (docs/emulator.md, thesis 6.1): the upper joint stands the head
# up in 0.9 s of forward drive, the lower joint sets the stance with its reverse drive.
PREVIEW_UPPER = PreviewJoint("upper_joint", 90.0, 100.0, "forward")
PREVIEW_LOWER = PreviewJoint("lower_joint", 30.0, 30.0, "reverse")
OPEN_POSE = (PREVIEW_LOWER.maximum, PREVIEW_UPPER.maximum)


def pose_frames(
    timeline: list[tuple[int, MotorCode]], *, start: tuple[float, float] = OPEN_POSE, fps: float = 25.0
) -> list[tuple[float, float, float]]:
    """(t_ms, lower_deg, upper_deg) samples of a motion's timeline for animating the wireframe.

    `timeline` is `Motion.timeline()`: (ms, MotorCode) at every change. The joints integrate
    at the preview rates between their stops, the same model as the emulator's.
    """
    if not timeline:
        return [(0.0, *start)]
    end = timeline[-1][0]
    step_ms = 1000.0 / fps
    lower, upper = start
    frames: list[tuple[float, float, float]] = []
    index = 0
    code = timeline[0][1]
    t = 0.0
    while True:
        frames.append((t, lower, upper))
        if t >= end:
            break
        t_next = min(end, t + step_ms)
        # integrate through every change inside (t, t_next]
        while True:
            boundary = timeline[index + 1][0] if index + 1 < len(timeline) else end
            seg_end = min(boundary, t_next)
            dt = (seg_end - t) / 1000.0
            lower = _integrate(PREVIEW_LOWER, lower, code, dt)
            upper = _integrate(PREVIEW_UPPER, upper, code, dt)
            t = seg_end
            if boundary <= t_next and index + 1 < len(timeline):
                index += 1
                code = timeline[index][1]
            if t >= t_next:
                break
    return frames


def _integrate(joint: PreviewJoint, value: float, code: MotorCode, dt: float) -> float:
    drive = code[joint.motor_key].key
    if drive == "stop" or dt <= 0:
        return value
    sign = 1.0 if drive == joint.opening else -1.0
    return min(joint.maximum, max(0.0, value + sign * joint.rate * dt))
