"""Draw what the emulated robot did: the top-down path and the final pose and stance.

matplotlib is imported only when drawing, so the emulator and ``babi`` start fast.
"""

from __future__ import annotations

import math
import os
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

from babi.errors import ConfigError

if TYPE_CHECKING:
    from firmware_emulator.body import BodyParams
    from firmware_emulator.emulator import Emulator

RENDER_SUFFIXES = (".png", ".svg")


def _outline(params: BodyParams, x_m: float, y_m: float, heading_deg: float) -> list[tuple[float, float]]:
    """Chassis corners for an axle-midpoint pose."""
    c, s = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
    front = (params.length_mm / 2 - params.axle_offset_mm) / 1000.0
    back = -(params.length_mm / 2 + params.axle_offset_mm) / 1000.0
    half = params.width_mm / 2000.0
    corners = [(front, half), (back, half), (back, -half), (front, -half)]
    return [(x_m + c * u - s * v, y_m + s * u + c * v) for u, v in corners]


def render(emulator: Emulator, path: str | os.PathLike[str]) -> Path:
    """Write a PNG or SVG (by extension) of the trajectory, final pose and stance."""
    path = Path(path)
    if path.suffix.lower() not in RENDER_SUFFIXES:
        raise ConfigError(f"cannot render to {str(path)!r}: use a .png or .svg file name")

    try:
        import matplotlib
    except ImportError:
        raise ConfigError(
            f"cannot render to {str(path)!r}: drawing needs matplotlib, an optional part: pip install 'babi[plot]'"
        ) from None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Polygon

    body = emulator.body
    params = body.params
    state = emulator.state()
    trail = np.array([*emulator.trajectory, (state["t"], state["x_m"], state["y_m"], state["heading_deg"])])

    fig = plt.figure(figsize=(11, 6.2), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(2.1, 1), height_ratios=(1.3, 1))
    top = fig.add_subplot(grid[:, 0])
    side = fig.add_subplot(grid[0, 1])
    text = fig.add_subplot(grid[1, 1])

    # --- top view -------------------------------------------------------------------
    points = trail[:, 1:3]
    if len(points) > 1:
        segments = np.stack([points[:-1], points[1:]], axis=1)
        line = LineCollection(list(segments), cmap="viridis", linewidths=2.2)
        line.set_array(trail[1:, 0])
        top.add_collection(line)
        fig.colorbar(line, ax=top, label="time [s]", shrink=0.6, pad=0.01)
    _t0, x0, y0, h0 = trail[0]
    top.add_patch(Polygon(_outline(params, x0, y0, h0), closed=True, fill=False, ls="--", ec="0.6", label="start"))
    top.add_patch(Polygon(body.outline_m(), closed=True, fc="#f4b183", ec="#9c4f1a", alpha=0.85, label="final pose"))
    wheel_len, wheel_w = 0.030, 0.010
    c, s = body.chassis.rotation_vector
    for wx, wy in body.wheel_points_m()[:2]:
        corners = [
            (u, v)
            for u, v in (
                (wheel_len / 2, wheel_w / 2),
                (-wheel_len / 2, wheel_w / 2),
                (-wheel_len / 2, -wheel_w / 2),
                (wheel_len / 2, -wheel_w / 2),
            )
        ]
        top.add_patch(Polygon([(wx + c * u - s * v, wy + s * u + c * v) for u, v in corners], fc="0.15"))
    cx, cy = body.wheel_points_m()[2]
    top.add_patch(Circle((cx, cy), 0.006, fc="0.4"))
    arrow = 0.07
    top.annotate(
        "",
        xy=(state["x_m"] + c * arrow, state["y_m"] + s * arrow),
        xytext=(state["x_m"], state["y_m"]),
        arrowprops={"arrowstyle": "-|>", "color": "#c00000", "lw": 2},
    )
    for index, box in enumerate(body.boxes):
        verts = [(v.x / 1000.0, v.y / 1000.0) for v in (box.body.local_to_world(p) for p in box.shape.get_vertices())]
        top.add_patch(
            Polygon(verts, closed=True, fc="#9dc3e6", ec="#1f4e79", alpha=0.8, label="free box" if index == 0 else None)
        )
    everything = np.vstack(
        [points, np.array(body.outline_m()), np.array(_outline(params, x0, y0, h0))]
        + [
            np.array([(v.x / 1000.0, v.y / 1000.0) for v in (b.body.local_to_world(p) for p in b.shape.get_vertices())])
            for b in body.boxes
        ]
    )
    lo, hi = everything.min(axis=0), everything.max(axis=0)
    centre, span = (lo + hi) / 2, float((hi - lo).max()) + 0.1
    top.set_xlim(centre[0] - span / 2, centre[0] + span / 2)
    top.set_ylim(centre[1] - span / 2, centre[1] + span / 2)
    top.set_aspect("equal", adjustable="box")
    top.grid(True, alpha=0.3)
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("top view: front-axle midpoint path; arrow = face direction", fontsize=10)
    top.legend(loc="best", fontsize=8)

    # --- side view (the stance model of docs/emulator.md) ----------------------------
    lower = math.radians(body.lower_joint.value)
    upper = math.radians(body.upper_joint.value)
    half_len = params.length_mm / 2
    hip_y = params.leg_length_mm * math.sin(lower)
    foot_x = half_len - params.leg_length_mm * math.cos(lower)
    side.plot([-half_len - 20, half_len + 40], [0, 0], color="0.3", lw=1)
    side.plot([foot_x, half_len], [0, hip_y], color="0.15", lw=4, solid_capstyle="round", label="legs (lower joint)")
    side.add_patch(
        Polygon(
            [
                (-half_len, hip_y),
                (half_len, hip_y),
                (half_len, hip_y + params.closed_height_mm),
                (-half_len, hip_y + params.closed_height_mm),
            ],
            fc="#f4b183",
            ec="#9c4f1a",
        )
    )
    hinge = (half_len, hip_y + params.closed_height_mm)
    tip = (hinge[0] - params.head_rise_mm * math.cos(upper), hinge[1] + params.head_rise_mm * math.sin(upper))
    side.plot(
        [hinge[0], tip[0]],
        [hinge[1], tip[1]],
        color="#2f5597",
        lw=6,
        solid_capstyle="round",
        label="head (upper joint)",
    )
    camera_y = tip[1] + 15 * body.camera.value
    side.plot([tip[0], tip[0]], [tip[1], camera_y], color="#7030a0", lw=3)
    side.plot(tip[0], camera_y, "o", color="#7030a0", ms=6, label="camera")
    for level, name in ((params.closed_height_mm, "closed 36"), (170.0, "open 170")):
        side.axhline(level, color="0.6", ls=":", lw=1)
        side.text(-half_len - 15, level + 2, name, fontsize=7, color="0.4")
    side.axhline(state["height_mm"], color="#c00000", lw=1, alpha=0.7)
    side.set_xlim(-half_len - 20, half_len + 40)
    side.set_ylim(-5, 200)
    side.set_aspect("equal")
    side.set_title(f"side view: height {state['height_mm']:.0f} mm ({state['form']})", fontsize=10)
    side.set_xlabel("mm")
    side.legend(loc="upper left", fontsize=7)

    text.axis("off")
    running = ", ".join(f"{k} {v}" for k, v in state["motors"].items() if v != "stop") or "all stopped"
    motors = "\n  ".join(textwrap.wrap(f"{emulator.motors} ({running})", 44))
    lines = [
        f"t = {state['t']:.2f} s simulated",
        f"frames {emulator.frame_count}, discarded runs {emulator.malformed_count}, "
        f"watchdog stops {len(emulator.watchdog_trips)}",
        f"x = {state['x_m']:+.3f} m, y = {state['y_m']:+.3f} m",
        f"heading {state['heading_deg']:+.1f} deg (turned {state['yaw_deg']:+.0f} deg in all)",
        f"lower joint {state['lower_joint_deg']:.1f} deg, upper joint {state['upper_joint_deg']:.1f} deg",
        f"camera lift {state['camera_lift']:.2f}, height {state['height_mm']:.1f} mm",
        f"motors: {motors}",
    ]
    for box_index, box in enumerate(state.get("boxes", [])):
        lines.append(f"box {box_index + 1}: x = {box['x_m']:+.3f} m, y = {box['y_m']:+.3f} m")
    text.text(0.0, 0.9, "\n".join(lines), va="top", family="monospace", fontsize=8)

    fig.suptitle("BaBi emulator")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
