"""The 3-D capture's GIF: the servicer's base (its box to scale, turning),
the arm, the target (the box of its mass and inertia, :func:`envelope`) with
its grasp fixture, and the estimated target pose as a translucent ghost.

>>> animate_3d(run, "capture.gif", frames=80, fps=10)

Every frame is one sample of the run's history (:attr:`Capture3DRun.t`),
evenly spaced in time.  The true target is where the run had it: its exact
propagation during the approach, the grasp integrator's state during contact
and hold, and after the lock the gripper's pose carrying it (the lock's
``lock_pose``).  The ghost is the filter's best estimate at the frame's time
(:meth:`Track.at`: the newest estimate available by then, predicted forward),
drawn up to t_c, the last sample the sensor takes; after t_c the estimate
is no longer needed and the ghost is left out.  Drawn by matplotlib's
``mplot3d`` and written by its ``PillowWriter``, without anti-aliasing, so the
GIF keeps a handful of colours.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy.spatial.transform import Rotation

from spacearm.animation import BOX_EDGES, _polyline, _segments, base_box, box_corners, link_points
from spacearm.mission.approach import envelope
from spacearm.mission.contact import S_C, S_Q

FRAME_PX = (560, 480)   # width, height of a frame [px]
DPI = 100
# the box's 6 faces as corner indices (corner k at the signs of k's bits)
BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4),
             (1, 3, 7, 5))


def gif_bytes(frames: int) -> float:
    """Memory of the frames the GIF writer holds [bytes], for the budget."""
    return float(frames) * FRAME_PX[0] * FRAME_PX[1] * 4.0


def frame_indices(t: np.ndarray, frames: int) -> np.ndarray:
    """The indices of ``frames`` samples of the history's times ``t`` evenly
    spread in time (the run's steps differ from phase to phase)."""
    m = max(1, min(int(frames), len(t)))
    want = np.linspace(float(t[0]), float(t[-1]), m)
    k = np.clip(np.searchsorted(t, want), 0, len(t) - 1)
    return np.unique(k)


def target_poses(run, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The true target's centre of mass (m, 3) and attitude (m, 3, 3) at the
    samples ``k`` of the run's history."""
    sc, g = run.scenario, run.grasp
    tgt, robot = sc.target, sc.robot
    na, ng = len(run.t_approach) - 1, len(g.t)
    com, R = np.empty((len(k), 3)), np.empty((len(k), 3, 3))
    for j, i in enumerate(k):
        if i < na:                                   # free, before the grasp
            c, quat, _ = tgt.state_at(float(run.t_approach[i]))
        elif i < na + ng:                            # the grasp integrator's
            s = g.target[i - na]
            c, quat = s[S_C:S_C + 3], s[S_Q:S_Q + 4]
        else:                                        # locked in the gripper
            c_local, R_local = run.lock_pose
            T = robot.frame_pose(run.q_lock[i - na - ng + 1], sc.gripper.link)
            com[j] = T[:3, 3] + T[:3, :3] @ c_local
            R[j] = T[:3, :3] @ R_local
            continue
        com[j] = c
        R[j] = Rotation.from_quat(quat).as_matrix()
    return com, R


def ghost_poses(run, times: np.ndarray) -> list[tuple[np.ndarray, np.ndarray] | None]:
    """The estimated target pose (com, R) at each time up to t_c, None after
    (and before the first sample arrives)."""
    track, tc = run.track, run.scenario.t_capture
    out: list[tuple[np.ndarray, np.ndarray] | None] = []
    for t in times:
        if t > tc + 1e-9 or not len(track.available) or t < track.available[0]:
            out.append(None)
            continue
        est = track.at(float(t))
        out.append((np.asarray(est.com, float), Rotation.from_quat(est.quat).as_matrix()))
    return out


def _box(half: np.ndarray, V: np.ndarray, com, R) -> np.ndarray:
    """(8, 3) world corners of the target's envelope box."""
    T = np.eye(4)
    T[:3, :3] = R @ V
    T[:3, 3] = com
    return box_corners(2.0 * half, T)


def _fixture_segment(tgt, fx, com, R) -> np.ndarray:
    """(2, 3) the bar's axis ends in the world."""
    mid = com + R @ (fx.position - tgt.com)
    ax = R @ fx.axis * (0.5 * fx.length)
    return np.array([mid - ax, mid + ax])


def _phase(run, t: float) -> str:
    g = run.grasp
    if t < float(g.t[0]) - 1e-9:
        return "approach"
    if not math.isfinite(g.t_closure) or t < g.t_closure - 1e-9:
        return "grasp (contact)"
    if len(run.t_lock) and t >= float(run.t_lock[0]) - 1e-9:
        return "locked, detumbling"
    return "held (compliant)"


def animate_3d(run, path, *, frames: int = 80, fps: float = 10.0) -> Path:
    """A GIF of a :class:`~spacearm.mission.capture3d.Capture3DRun` (see the
    module's docstring): ``frames`` evenly spaced samples at ``fps``."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    sc = run.scenario
    robot, tgt, fx = sc.robot, sc.target, sc.fixture
    t_all, q_all = run.t, run.q
    k = frame_indices(t_all, frames)
    times = t_all[k]
    half, V = envelope(tgt)
    box = base_box(robot)
    scenes, bases = [], []
    for i in k:
        q = q_all[i].copy()
        q[3:7] /= np.linalg.norm(q[3:7])
        scenes.append(link_points(robot, q))
        if box is not None:
            bases.append(box_corners(box[0], robot.frame_pose(q, robot.link_names[0]) @ box[1]))
    com, R = target_poses(run, k)
    targets = [_box(half, V, com[j], R[j]) for j in range(len(k))]
    bars = [_fixture_segment(tgt, fx, com[j], R[j]) for j in range(len(k))]
    ghosts = [None if g is None else (_box(half, V, *g), _fixture_segment(tgt, fx, *g))
              for g in ghost_poses(run, times)]

    pts = np.vstack([s[0] for s in scenes] + bases + targets)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    span = 0.5 * float(np.max(hi - lo)) * 1.05 + 0.05

    fig = Figure(figsize=(FRAME_PX[0] / DPI, FRAME_PX[1] / DPI), dpi=DPI)
    ax = fig.add_axes((0.0, 0.0, 1.0, 0.93), projection="3d")
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        set_lim(c - span, c + span)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22.0, azim=-60.0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    (arm,) = ax.plot([], [], [], color="#1f77b4", lw=3, label="arm")
    (dots,) = ax.plot([], [], [], "o", color="black", ms=3)
    (base,) = ax.plot([], [], [], color="#34495e", lw=1.2, label="servicer base")
    (target,) = ax.plot([], [], [], color="#8a5a00", lw=1.2, label="target")
    (bar,) = ax.plot([], [], [], color="#c0392b", lw=4, solid_capstyle="butt",
                     label="fixture")
    ghost = Poly3DCollection([], facecolor="#f0c27b", edgecolor="#8a5a00", alpha=0.18,
                             linewidths=0.5, label="estimate (ghost)")
    ax.add_collection3d(ghost)
    (ghost_bar,) = ax.plot([], [], [], color="#c0392b", lw=2, alpha=0.4)
    ax.legend(loc="upper left", fontsize=7, frameon=False)
    title = fig.suptitle("", fontsize=9)

    def edges(c):
        return _polyline(np.array([(c[a], c[b]) for a, b in BOX_EDGES]))

    def draw(j):
        origins, parents, _ = scenes[j]
        line = _polyline(_segments(origins, parents))
        arm.set_data_3d(line[:, 0], line[:, 1], line[:, 2])
        dots.set_data_3d(origins[:, 0], origins[:, 1], origins[:, 2])
        if bases:
            e = edges(bases[j])
            base.set_data_3d(e[:, 0], e[:, 1], e[:, 2])
        else:
            base.set_data_3d(origins[:1, 0], origins[:1, 1], origins[:1, 2])
        e = edges(targets[j])
        target.set_data_3d(e[:, 0], e[:, 1], e[:, 2])
        b = bars[j]
        bar.set_data_3d(b[:, 0], b[:, 1], b[:, 2])
        g = ghosts[j]
        if g is None:
            ghost.set_verts([])
            ghost_bar.set_data_3d([], [], [])
        else:
            c, gb = g
            ghost.set_verts([c[list(f)] for f in BOX_FACES])
            ghost_bar.set_data_3d(gb[:, 0], gb[:, 1], gb[:, 2])
        t = float(times[j])
        title.set_text(f"{sc.name}  t = {t:6.2f} s  {_phase(run, t)}"
                       f"   (t_c = {sc.t_capture:g} s)")
        return [arm, dots, base, target, bar, ghost, ghost_bar, title]

    anim = FuncAnimation(fig, draw, frames=len(k), blit=False)
    path = Path(path)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=DPI)
    return path


def draw_scene(sc, q: np.ndarray, s: np.ndarray, t: float) -> Figure:
    """One frame of a 3-D capture's scene (the Gymnasium environment's
    ``render``): the robot at ``q``, the target of the free-body state ``s``
    (``contact.STATE``), at time ``t``."""
    robot, tgt, fx = sc.robot, sc.target, sc.fixture
    half, V = envelope(tgt)
    q = np.array(q, float)
    q[3:7] /= np.linalg.norm(q[3:7])
    origins, parents, _ = link_points(robot, q)
    com, R = s[S_C:S_C + 3], Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
    corners = _box(half, V, com, R)
    pts = [origins, corners]
    box = base_box(robot)
    if box is not None:
        pts.append(box_corners(box[0], robot.frame_pose(q, robot.link_names[0]) @ box[1]))
    allp = np.vstack(pts)
    centre = 0.5 * (allp.min(axis=0) + allp.max(axis=0))
    span = 0.5 * float(np.max(allp.max(axis=0) - allp.min(axis=0))) * 1.05 + 0.05
    fig = Figure(figsize=(FRAME_PX[0] / DPI, FRAME_PX[1] / DPI), dpi=DPI)
    ax = fig.add_axes((0.0, 0.0, 1.0, 0.93), projection="3d")
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        set_lim(c - span, c + span)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22.0, azim=-60.0)
    line = _polyline(_segments(origins, parents))
    ax.plot(line[:, 0], line[:, 1], line[:, 2], color="#1f77b4", lw=3)
    for c, color in zip(pts[1:][::-1] if box is not None else [corners],
                        ("#34495e", "#8a5a00") if box is not None else ("#8a5a00",)):
        e = _polyline(np.array([(c[a], c[b]) for a, b in BOX_EDGES]))
        ax.plot(e[:, 0], e[:, 1], e[:, 2], color=color, lw=1.2)
    b = _fixture_segment(tgt, fx, com, R)
    ax.plot(b[:, 0], b[:, 1], b[:, 2], color="#c0392b", lw=4)
    fig.suptitle(f"{sc.name}  t = {t:6.3f} s", fontsize=9)
    return fig


__all__ = ["animate_3d", "draw_scene", "frame_indices", "ghost_poses", "gif_bytes", "target_poses"]
