"""The face on the phone screen as SVG, drawn from genes p1..p6 (thesis 3.4.2(4), 5.3, Fig. 44).

Eyes are white ellipses with a pupil: p1 sets how open they are, p2 tilts them (outer corners
down for sad, up for cheerful). Eyebrows are bars: p3 raises them, p4 slants them (inner ends
up for worried, down for an angry V). The mouth is two quadratic curves between its corners:
p5 bends it (frown to smile), p6 opens it.

While the robot speaks, the face cycles through frames a -> b -> c (Fig. 44): the mouth opens
in steps and the eyes narrow a little; `talking_frames` gives the three faces and
`talking_svg` one SVG that animates them (SMIL, plays in any browser).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

from babi.design.genes import GENE_MAX, GENE_MIN, NEUTRAL, Genes
from babi.errors import DesignError

Frame = Literal["a", "b", "c"]
TALK_FRAMES: tuple[Frame, ...] = ("a", "b", "c")
TALK_PERIOD_MS = 450

SIZE = 200
BACKGROUND = "#1d2633"
SCREEN_EDGE = "#3b4a5e"
FEATURE = "#f2f2f2"
PUPIL = "#1d2633"
MOUTH_FILL = "#c8414f"

EYE_Y = 88.0
EYE_DX = 36.0
EYE_RX = 19.0
EYE_RY_MAX = 19.0
MOUTH_Y = 148.0
MOUTH_HALF = 34.0


@dataclass(frozen=True, slots=True)
class FaceParams:
    """p1..p6 as reals 0..10, so talking frames can sit between integer designs."""

    eye_open: float
    eye_tilt: float
    brow_height: float
    brow_slant: float
    mouth_curve: float
    mouth_open: float

    @classmethod
    def of(cls, genes: Genes | Sequence[float]) -> FaceParams:
        values = genes.values[:6] if isinstance(genes, Genes) else tuple(genes)[:6]
        if len(values) != 6:
            raise DesignError(f"a face needs genes p1..p6, got {list(values)!r}")
        for i, v in enumerate(values):
            if not GENE_MIN <= float(v) <= GENE_MAX:
                raise DesignError(f"face gene p{i + 1} must be within {GENE_MIN}..{GENE_MAX}, got {v!r}")
        return cls(*(float(v) for v in values))

    def talking(self, frame: Frame) -> FaceParams:
        """Fig. 44: a is the designed face, b and c open the mouth further and narrow the eyes."""
        if frame == "a":
            return self
        step = {"b": 1, "c": 2}.get(frame)
        if step is None:
            raise DesignError(f"talking frame must be one of a, b, c, got {frame!r}")
        return replace(
            self,
            mouth_open=min(GENE_MAX, self.mouth_open + 2.0 * step),
            eye_open=max(GENE_MIN, self.eye_open - 1.0 * step),
        )


def talking_frames(genes: Genes | Sequence[float]) -> list[FaceParams]:
    base = FaceParams.of(genes)
    return [base.talking(f) for f in TALK_FRAMES]


def face_svg(genes: Genes | Sequence[float] | FaceParams, *, frame: Frame = "a", size: int = SIZE) -> str:
    face = genes if isinstance(genes, FaceParams) else FaceParams.of(genes)
    return _document(_features(face.talking(frame)), size)


def talking_svg(genes: Genes | Sequence[float], *, period_ms: int = TALK_PERIOD_MS, size: int = SIZE) -> str:
    """One SVG that shows frames a, b, c in turn, forever (discrete SMIL animation)."""
    groups = []
    n = len(TALK_FRAMES)
    for index, face in enumerate(talking_frames(genes)):
        values = ";".join("visible" if k == index else "hidden" for k in range(n))
        groups.append(
            f'<g visibility="{"visible" if index == 0 else "hidden"}">'
            f'<animate attributeName="visibility" values="{values}" dur="{period_ms * n / 1000:g}s" '
            f'calcMode="discrete" repeatCount="indefinite"/>{_features(face)}</g>'
        )
    return _document("".join(groups), size)


def _document(body: str, size: int) -> str:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}" viewBox="0 0 {SIZE} {SIZE}">'
        f'<rect x="4" y="4" width="{SIZE - 8}" height="{SIZE - 8}" rx="26" fill="{BACKGROUND}" '
        f'stroke="{SCREEN_EDGE}" stroke-width="4"/>'
        f"{body}</svg>\n"
    )


def _features(face: FaceParams) -> str:
    return "".join(
        [
            _eye(face, -1),
            _eye(face, +1),
            _brow(face, -1),
            _brow(face, +1),
            _mouth(face),
        ]
    )


def _eye(face: FaceParams, side: int) -> str:
    """`side` -1 is the eye on the viewer's left, whose outer corner is its left end."""
    cx = SIZE / 2 + side * EYE_DX
    ry = 1.5 + (EYE_RY_MAX - 1.5) * face.eye_open / GENE_MAX
    tilt = (face.eye_tilt - NEUTRAL) * 4.0 * -side
    pupil_r = min(8.0, ry * 0.75)
    pupil = f'<circle cx="{cx:.2f}" cy="{EYE_Y:.2f}" r="{pupil_r:.2f}" fill="{PUPIL}"/>' if ry > 3.0 else ""
    return (
        f'<g transform="rotate({tilt:.2f} {cx:.2f} {EYE_Y:.2f})">'
        f'<ellipse cx="{cx:.2f}" cy="{EYE_Y:.2f}" rx="{EYE_RX:.2f}" ry="{ry:.2f}" fill="{FEATURE}"/>'
        f"{pupil}</g>"
    )


def _brow(face: FaceParams, side: int) -> str:
    cx = SIZE / 2 + side * EYE_DX
    base_y = EYE_Y - EYE_RY_MAX - 9.0 - (face.brow_height - NEUTRAL) * 2.6
    slant = (face.brow_slant - NEUTRAL) * 2.4
    inner_x, outer_x = cx - side * 19.0, cx + side * 19.0
    inner_y, outer_y = base_y + slant, base_y - 0.5 * slant
    return (
        f'<line x1="{outer_x:.2f}" y1="{outer_y:.2f}" x2="{inner_x:.2f}" y2="{inner_y:.2f}" '
        f'stroke="{FEATURE}" stroke-width="6" stroke-linecap="round"/>'
    )


def _mouth(face: FaceParams) -> str:
    cx = SIZE / 2
    bend = (face.mouth_curve - NEUTRAL) * 3.2
    left, right = cx - MOUTH_HALF, cx + MOUTH_HALF
    corner_y = MOUTH_Y - bend
    upper_ctrl = MOUTH_Y + bend
    opening = face.mouth_open * 3.4
    if opening < 1.0:
        return (
            f'<path d="M {left:.2f} {corner_y:.2f} Q {cx:.2f} {upper_ctrl:.2f} {right:.2f} {corner_y:.2f}" '
            f'fill="none" stroke="{FEATURE}" stroke-width="5" stroke-linecap="round"/>'
        )
    # An open mouth narrows a little and its upper lip lifts, so wide open reads as an "O".
    half = MOUTH_HALF * (1.0 - 0.25 * face.mouth_open / GENE_MAX)
    left, right = cx - half, cx + half
    lifted = upper_ctrl - 0.8 * opening
    lower_ctrl = upper_ctrl + 2.0 * opening
    return (
        f'<path d="M {left:.2f} {corner_y:.2f} Q {cx:.2f} {lifted:.2f} {right:.2f} {corner_y:.2f} '
        f'Q {cx:.2f} {lower_ctrl:.2f} {left:.2f} {corner_y:.2f} Z" '
        f'fill="{MOUTH_FILL}" stroke="{FEATURE}" stroke-width="4" stroke-linejoin="round"/>'
    )
