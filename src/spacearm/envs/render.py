"""``render_mode="rgb_array"`` frames (matplotlib's Agg canvas, no window).

A tracking frame draws the arm (and its reference pose, dashed) beside the
joint errors of the episode so far; a capture frame draws the mission's
scene as ``spacearm mission``'s animation does: the chaser's base, its arm,
the tumbling debris with its grasp point, the end effector's path.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from spacearm.models import Robot

SIZE = (6.4, 3.2)  # [in] at 100 dpi: 640 x 320 frames
DPI = 100


def _pixels(fig: Figure) -> np.ndarray:
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def kinematic_robot(plant) -> Robot:
    """A tree with the plant's kinematics (the closed forms as URDF trees)."""
    if isinstance(plant, Robot):
        return plant
    raise TypeError(f"render: no kinematics for {type(plant).__name__}")


def link_points(robot: Robot, q: np.ndarray) -> tuple[list, np.ndarray]:
    """Segments (parent origin, child origin) of the tree and the two plot
    axes (x-y for a planar tree, x-z otherwise)."""
    axes = (0, 1) if robot.is_planar else (0, 2)
    pos = {name: robot.frame_pose(q, name)[:3, 3] for name in robot.link_names}
    segs = [(pos[p][list(axes)], pos[c][list(axes)])
            for c, p in zip(robot.link_names, robot.parents) if p is not None]
    return segs, np.array(axes)


def _draw_arm(ax, robot: Robot, q, style: dict) -> list:
    segs, _ = link_points(robot, q)
    pts = []
    for a, b in segs:
        ax.plot([a[0], b[0]], [a[1], b[1]], **style)
        pts += [a, b]
    return pts


def tracking_frame(task, x: np.ndarray, trail: list, t: float) -> np.ndarray:
    """A Tracking-v0 frame: the arm at plant state ``x`` and its reference
    pose, beside the joint errors of the observations ``trail`` so far."""
    n = task.n_joints
    robot = kinematic_robot(task.plant)
    q_full = np.array(x[:robot.nq])
    trail = np.array(trail)
    q_ref = q_full.copy()
    q_ref[robot.nq - n:] = trail[-1, 2 * n:3 * n]
    fig = Figure(figsize=SIZE, dpi=DPI)
    ax, ax_e = fig.subplots(1, 2)
    pts = _draw_arm(ax, robot, q_ref, {"color": "0.6", "ls": "--", "lw": 1.5})
    pts += _draw_arm(ax, robot, q_full, {"color": "C0", "lw": 3, "marker": "o", "ms": 4})
    pts = np.array(pts)
    span = max(float(np.max(np.abs(pts))) * 1.1, 0.1)
    ax.set_xlim(-span, span)
    ax.set_ylim(-span, span)
    ax.set_aspect("equal")
    ax.set_title(f"t = {t:.2f} s", fontsize=9)
    t = np.arange(trail.shape[0]) * task.step_time
    for i in range(n):
        ax_e.plot(t, np.degrees(trail[:, i]), lw=1, label=f"e{i + 1}")
    ax_e.set_xlim(0.0, max(task.max_steps * task.step_time, 1e-9))
    ax_e.set_xlabel("t [s]", fontsize=8)
    ax_e.set_ylabel("error [deg]", fontsize=8)
    ax_e.tick_params(labelsize=7)
    if n <= 8:
        ax_e.legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    return _pixels(fig)


def capture_frame(sc, plant, deb, x: np.ndarray, t: float, ee_path: list) -> np.ndarray:
    """A Capture-v0 frame of scenario ``sc``: the chaser ``plant`` at state
    ``x``, the debris ``deb`` and its grasp point at time ``t``, the
    gripper's path so far, as in the mission's GIF (the x-y plane)."""
    from spacearm.mission.figures import base_outline
    from spacearm.mission.planning import chain_to

    q = x[:plant.nq]
    chain = chain_to(plant, sc.gripper)
    root = plant.frame_pose(q, plant.link_names[0])
    shoulder = np.linalg.inv(root) @ plant.frame_pose(q, chain[0])[:, 3]
    base = base_outline(plant, q, max(0.3, float(np.max(np.abs(shoulder[:2])))))
    base = np.vstack([base, base[:1]])
    arm = np.array([plant.frame_pose(q, link)[:2, 3] for link in (*chain, sc.gripper)])
    ee = arm[-1]
    c = deb.centre_at(t)
    g = deb.grasp_point(t)[0]
    fig = Figure(figsize=(4.0, 4.0), dpi=DPI)
    ax = fig.subplots()
    ax.fill(base[:, 0], base[:, 1], color="0.8", ec="0.3")
    ax.plot(arm[:, 0], arm[:, 1], color="C0", lw=3, marker="o", ms=4)
    ax.add_patch(_circle(c, deb.radius))
    ax.plot([c[0], g[0]], [c[1], g[1]], color="C3", lw=1.5)
    ax.plot(*g, marker="x", color="C3", ms=8)
    path = np.array(ee_path)
    if path.size:
        ax.plot(path[:, 0], path[:, 1], color="C0", lw=0.8, alpha=0.5)
    pts = np.vstack([base, arm, [c + deb.radius, c - deb.radius]])
    lo, hi = pts.min(0) - 0.3, pts.max(0) + 0.3
    mid, span = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_aspect("equal")
    ax.set_title(f"{sc.name}: t = {t:.2f} s, |g - ee| = {np.linalg.norm(g - ee):.3f} m",
                 fontsize=8)
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    return _pixels(fig)


def _circle(c, r):
    from matplotlib.patches import Circle
    return Circle(tuple(c), r, fc="none", ec="C1", lw=2)
