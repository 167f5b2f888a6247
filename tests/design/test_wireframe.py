from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from babi.design.genes import Genes, motion_from_genes
from babi.design.wireframe import OPEN_POSE, body_model, design_pose, pose_frames, project, wireframe_svg
from babi.errors import DesignError


def test_the_model_has_32_lines_and_122_vertices() -> None:
    for pose in ((0, 0), OPEN_POSE, (12.5, 33.0)):
        m = body_model(*pose)
        assert m.line_count == 32
        assert m.vertex_count == 122
        used = {i for line in m.lines for i in line}
        assert used == set(range(122))  # every vertex is on a line
        assert all(len(line) >= 2 for line in m.lines)


def test_joint_angles_pose_the_model() -> None:
    closed = body_model(0, 0).vertices
    opened = body_model(*OPEN_POSE).vertices
    height = lambda v: v[:, 2].max() - v[:, 2].min()  # noqa: E731
    assert height(closed) < 60
    assert height(opened) > 150
    # the base (first box) does not move with the joints
    assert np.allclose(closed[:8], opened[:8])
    assert not np.allclose(body_model(30, 60).vertices, body_model(30, 70).vertices)
    assert not np.allclose(body_model(20, 60).vertices, body_model(30, 60).vertices)


def test_projection_changes_with_yaw_pitch_and_keeps_perspective() -> None:
    m = body_model(*OPEN_POSE)
    a = project(m, yaw=0, pitch=0)
    assert a.shape == (122, 2)
    assert not np.allclose(a, project(m, yaw=40, pitch=0))
    assert not np.allclose(a, project(m, yaw=0, pitch=25))
    # perspective: a nearer camera makes the picture larger
    near, far = project(m, distance=400), project(m, distance=1200)
    assert np.ptp(near[:, 0]) > np.ptp(far[:, 0]) * 1.5
    with pytest.raises(DesignError, match="inside the model"):
        project(m, distance=10)


def test_wireframe_svg_draws_every_line() -> None:
    root = ET.fromstring(wireframe_svg(*OPEN_POSE, yaw=20, pitch=10))
    paths = root.findall(".//{http://www.w3.org/2000/svg}path")
    assert len(paths) == 32
    assert wireframe_svg(0, 0) != wireframe_svg(*OPEN_POSE)


def test_pose_frames_follow_the_designed_motion_and_return() -> None:
    motion = motion_from_genes(Genes((5, 5, 5, 5, 5, 5, 10, 10, 10, 10)))
    frames = pose_frames(motion.timeline())
    lowest_upper = min(f[2] for f in frames)
    lowest_lower = min(f[1] for f in frames)
    assert lowest_upper == pytest.approx(OPEN_POSE[1] - 45, abs=1e-6)  # 450 ms at 100 deg/s
    assert lowest_lower == pytest.approx(OPEN_POSE[0] - 15, abs=1e-6)  # 500 ms at 30 deg/s
    assert frames[-1][1:] == pytest.approx(OPEN_POSE)
    assert frames[-1][0] == motion.duration_ms


def test_the_face_on_the_phone_follows_the_genes() -> None:
    eyes = slice(8 + 3 * 18 + 3 * 8, 8 + 3 * 18 + 3 * 8 + 24)  # base, 3 wheels, body, phone, camera
    mouth = slice(eyes.stop, eyes.stop + 8)

    def part(genes: list[int], which: slice) -> np.ndarray:
        return body_model(0, 0, genes).vertices[which]

    neutral = [5] * 6
    wide, slit = part([10, 5, 5, 5, 5, 5], eyes), part([0, 5, 5, 5, 5, 5], eyes)
    assert np.ptp(wide[:12, 1]) > 5 * np.ptp(slit[:12, 1])  # p1: eye height (y up the face)
    smile, frown = part([5, 5, 5, 5, 10, 0], mouth), part([5, 5, 5, 5, 0, 0], mouth)
    # p5: corners above the middle for a smile, below it for a frown
    assert smile[0, 1] > smile[4, 1] and frown[0, 1] < frown[4, 1]
    assert np.ptp(part([5, 5, 5, 5, 5, 10], mouth)[:, 0]) < np.ptp(part(neutral, mouth)[:, 0])  # p6 narrows it
    assert not np.allclose(part([5, 9, 5, 5, 5, 5], eyes), part(neutral, eyes))  # p2 tilts them
    with pytest.raises(DesignError, match="p1..p6"):
        body_model(0, 0, [11, 5, 5, 5, 5, 5])


def test_design_pose_is_where_the_motion_swings_to() -> None:
    still = Genes((5, 5, 5, 5, 5, 5, 0, 0, 0, 0))
    assert design_pose(still) == pytest.approx(OPEN_POSE)
    big = design_pose(Genes((5, 5, 5, 5, 5, 5, 10, 10, 10, 10)))
    assert big == pytest.approx((OPEN_POSE[0] - 15, OPEN_POSE[1] - 45))
