from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import pytest

from babi.design.face import FaceParams, face_svg, talking_frames, talking_svg
from babi.errors import DesignError

NS = {"s": "http://www.w3.org/2000/svg"}


def parse(svg: str) -> ET.Element:
    return ET.fromstring(svg)


def eye_heights(svg: str) -> list[float]:
    return [float(e.get("ry")) for e in parse(svg).iterfind(".//s:ellipse", NS)]  # type: ignore[arg-type]


def mouth_points(svg: str) -> list[float]:
    path = list(parse(svg).iterfind(".//s:path", NS))[-1]
    return [float(v) for v in re.findall(r"-?\d+\.\d+", path.get("d", ""))]


def brows(svg: str) -> list[tuple[float, float, float, float]]:
    return [
        tuple(float(line.get(k)) for k in ("x1", "y1", "x2", "y2"))  # type: ignore[misc, arg-type]
        for line in parse(svg).iterfind(".//s:line", NS)
    ]


def face(**genes: int) -> list[int]:
    base = {"eye_open": 5, "eye_tilt": 5, "brow_height": 5, "brow_slant": 5, "mouth_curve": 5, "mouth_open": 0}
    base.update(genes)
    return [*base.values(), 0, 0, 0, 0]


def test_a_face_has_two_eyes_two_brows_and_a_mouth() -> None:
    root = parse(face_svg(face()))
    assert len(root.findall(".//s:ellipse", NS)) == 2
    assert len(root.findall(".//s:line", NS)) == 2
    assert len(root.findall(".//s:path", NS)) == 1


def test_p1_opens_the_eyes() -> None:
    heights = [eye_heights(face_svg(face(eye_open=v)))[0] for v in range(11)]
    assert heights == sorted(heights) and heights[10] > 5 * heights[0]


def test_p3_raises_and_p4_slants_the_brows() -> None:
    low = brows(face_svg(face(brow_height=0)))
    high = brows(face_svg(face(brow_height=10)))
    assert high[0][1] < low[0][1] - 20  # SVG y grows downwards
    angry = brows(face_svg(face(brow_slant=10)))
    worried = brows(face_svg(face(brow_slant=0)))
    # (x2, y2) is the inner end: lower than the outer end when angry, higher when worried
    assert all(b[3] > b[1] for b in angry) and all(b[3] < b[1] for b in worried)


def test_p5_bends_the_mouth_into_a_smile_or_a_frown() -> None:
    smile = mouth_points(face_svg(face(mouth_curve=10)))
    frown = mouth_points(face_svg(face(mouth_curve=0)))
    # M x0 y0 Q cx cy x1 y1: a smile's corners sit above its middle control point
    assert smile[1] < smile[3] and frown[1] > frown[3]


def test_p6_opens_the_mouth() -> None:
    closed = parse(face_svg(face(mouth_open=0))).findall(".//s:path", NS)[0]
    opened = parse(face_svg(face(mouth_open=8))).findall(".//s:path", NS)[0]
    assert closed.get("fill") == "none" and opened.get("fill") not in (None, "none")
    assert opened.get("d", "").endswith("Z")


def test_talking_frames_open_the_mouth_a_b_c() -> None:
    a, b, c = talking_frames(face(mouth_open=2, eye_open=6))
    assert a.mouth_open < b.mouth_open < c.mouth_open
    assert a.eye_open > b.eye_open > c.eye_open
    svgs = {face_svg(face(mouth_open=2), frame=f) for f in "abc"}
    assert len(svgs) == 3
    animated = parse(talking_svg(face()))
    groups = animated.findall("s:g", NS)
    assert len(groups) == 3
    assert [g.find("s:animate", NS).get("values") for g in groups] == [  # type: ignore[union-attr]
        "visible;hidden;hidden",
        "hidden;visible;hidden",
        "hidden;hidden;visible",
    ]


def test_bad_face_genes_are_errors() -> None:
    with pytest.raises(DesignError, match="p1..p6"):
        FaceParams.of([1, 2])
    with pytest.raises(DesignError, match="p2"):
        FaceParams.of([1, 12, 1, 1, 1, 1])
    with pytest.raises(DesignError, match="a, b, c"):
        FaceParams.of([1] * 6).talking("d")  # type: ignore[arg-type]
