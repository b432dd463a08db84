"""Animations of a simulated arm of any size: 2-D for planar robots, 3-D for
spatial ones (matplotlib's ``mplot3d``), written by matplotlib's GIF writer.

The arm is drawn from the robot's own kinematics (``Robot.frame_pose``):
one segment from each link frame to its parent's, a dot per joint, a
floating base to scale (:func:`base_box`: the root link's URDF collision or
visual box, else the uniform box of its mass and inertia) turning with the
root link, a fixed root as a square, and for spatial robots a small frame
triad at the end effector.  The paper's two-link arm (``FixedBaseArm``, ``FreeFloatingArm``)
is drawn through its URDF twin (``Robot.from_arm``), whose configuration is
the same vector.

>>> animate_run(result, "arm.gif", frames=80)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from spacearm import plots

FRAME_PX = (480, 480)   # width, height of a frame [px]
DPI = 100


def robot_of(plant):
    """The ``Robot`` that draws ``plant`` (every plant is one)."""
    from spacearm.models import Robot

    if isinstance(plant, Robot):
        return plant
    raise TypeError(f"animate: cannot draw a {type(plant).__name__}")


def link_points(robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origins (L, 3), parent index of each link (-1: none), end-effector
    rotation (3, 3)) of every link frame at configuration ``q``."""
    names = robot.link_names
    index = {n: i for i, n in enumerate(names)}
    poses = [robot.frame_pose(q, n) for n in names]
    origins = np.array([T[:3, 3] for T in poses])
    parents = np.array([index[p] if p is not None else -1 for p in robot.parents])
    return origins, parents, poses[-1][:3, :3]


def _urdf_box(robot) -> tuple[np.ndarray, np.ndarray] | None:
    """(size (3,), pose (4x4) in the root link's frame) of the root link's
    ``<collision>`` box, else its ``<visual>`` box, in the robot's URDF file;
    None without one (or without a file)."""
    import xml.etree.ElementTree as ET

    src = Path(str(getattr(robot, "source", "")))
    try:
        root = ET.parse(src).getroot() if src.is_file() else None
    except (OSError, ET.ParseError):
        return None
    if root is None:
        return None
    link = next((e for e in root.findall("link") if e.get("name") == robot.link_names[0]),
                None)
    for kind in ("collision", "visual"):
        for el in ([] if link is None else link.findall(kind)):
            box = el.find("geometry/box")
            if box is None:
                continue
            try:
                size = np.array([float(v) for v in box.get("size", "").split()])
                origin = el.find("origin")
                xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin
                                                   is not None else "0 0 0").split()])
                rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin
                                                   is not None else "0 0 0").split()])
            except ValueError:
                continue
            if size.shape != (3,) or xyz.shape != (3,) or rpy.shape != (3,):
                continue
            from scipy.spatial.transform import Rotation

            T = np.eye(4)
            T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()  # URDF: fixed-axis rpy
            T[:3, 3] = xyz
            return np.abs(size), T
    return None


def base_box(robot) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The floating base drawn to scale: (size (3,) [m], pose (4x4) in the root
    link's frame, where it came from).  The root link's collision or visual
    box where its URDF gives one; else the uniform box with the root body's
    mass and inertia (principal axes of the inertia about its centre of mass,
    ``a^2 = 6 (I_yy + I_zz - I_xx) / m`` and its permutations); None for a
    fixed base or a body no box matches (a point mass)."""
    from spacearm.models import spatial as sp

    if not robot.base_type.floating:
        return None
    got = _urdf_box(robot)
    if got is not None:
        return got[0], got[1], "URDF box"
    bi = int(robot.tree.link_body[0])
    body = robot.tree.body[bi]
    m = float(body[sp.B_MASS])
    Ic = body[sp.B_ICOM:sp.B_ICOM + 9].reshape(3, 3)
    if m <= 0:
        return None
    w, E = np.linalg.eigh(0.5 * (Ic + Ic.T))
    sq = 6.0 * (w.sum() - 2.0 * w) / m
    if np.any(sq <= 0) or not np.all(np.isfinite(sq)):
        return None
    T = np.linalg.inv(robot.tree.link_pose[0])   # body frame in the link frame
    B = np.eye(4)
    B[:3, :3] = E
    B[:3, 3] = body[sp.B_COM:sp.B_COM + 3]
    return np.sqrt(sq), T @ B, "inertia box"


BOX_EDGES = ((0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4),
             (0, 4), (1, 5), (2, 6), (3, 7))


def box_corners(size: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(8, 3) corners of a box of ``size`` at ``pose`` (4x4), corner k at
    the signs of the bits of k (x: bit 2, y: bit 1, z: bit 0)."""
    signs = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)]) * 2.0 - 1.0
    local = 0.5 * signs * size
    return local @ pose[:3, :3].T + pose[:3, 3]


def _segments(origins: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(S, 2, 3) parent-to-child segments, with NaN rows between them."""
    segs = [(origins[p], origins[i]) for i, p in enumerate(parents) if p >= 0]
    if not segs:
        return np.zeros((0, 2, 3))
    return np.array(segs)


def _polyline(segs: np.ndarray) -> np.ndarray:
    """The segments as one polyline broken by NaN rows (one artist)."""
    if segs.shape[0] == 0:
        return np.zeros((0, 3))
    nan = np.full((segs.shape[0], 1, 3), np.nan)
    return np.concatenate([segs, nan], axis=1).reshape(-1, 3)


def frame_count(result, frames: int) -> int:
    return max(1, min(int(frames), int(result.t.size)))


def animate_run(result, path: str | Path, *, frames: int = 100, fps: float = 20.0,
                label: str | None = None) -> Path:
    """A GIF of ``result``'s arm over the run (``frames`` evenly spaced samples)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    robot = robot_of(result.plant)
    nq = robot.nq
    x = result.x
    k = np.unique(np.linspace(0, result.t.size - 1, frame_count(result, frames)).astype(int))
    scenes, boxes = [], []
    box = base_box(robot)
    for i in k:
        q = np.array(plots.finite(x[i, :nq], 1e6), dtype=float)
        if robot.base == "free":
            nrm = np.linalg.norm(q[3:7])
            q[3:7] = q[3:7] / nrm if nrm > 0 else (0.0, 0.0, 0.0, 1.0)
        scenes.append(link_points(robot, q))
        if box is not None:   # the base to scale, turning with the root link
            boxes.append(box_corners(box[0], robot.frame_pose(q, robot.link_names[0])
                                     @ box[1]))
    pts = np.vstack([s[0] for s in scenes] + boxes)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    half = 0.5 * float(np.max(hi - lo)) * 1.15 + 0.1
    planar = robot.is_planar
    fig = Figure(figsize=(FRAME_PX[0] / DPI, FRAME_PX[1] / DPI), dpi=DPI)
    color = plots.colors_for([label or "arm"])[0]
    aa = {"antialiased": False}
    if planar:
        ax = fig.add_axes((0.14, 0.1, 0.82, 0.82))
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        (arm,) = ax.plot([], [], color=color, lw=3, solid_capstyle="round", **aa)
        (dots,) = ax.plot([], [], "o", color="black", ms=4, **aa)
        (path_ee,) = ax.plot([], [], color="0.6", lw=1, ls="--", **aa)
        if box is None:
            (base,) = ax.plot([], [], "s", color="#34495e", mfc="#c9d6e3", ms=14, **aa)
        else:
            (base,) = ax.fill([], [], fc="#c9d6e3", ec="#34495e", lw=1.5, **aa)
    else:
        ax = fig.add_axes((0.0, 0.0, 1.0, 0.92), projection="3d")
        for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
            set_lim(c - half, c + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        (arm,) = ax.plot([], [], [], color=color, lw=3)
        (dots,) = ax.plot([], [], [], "o", color="black", ms=3)
        (path_ee,) = ax.plot([], [], [], color="0.6", lw=1, ls="--")
        if box is None:
            (base,) = ax.plot([], [], [], "s", color="#34495e", mfc="#c9d6e3", ms=12)
        else:
            (base,) = ax.plot([], [], [], color="#34495e", lw=1.2)
        triad = [ax.plot([], [], [], color=c, lw=1.5)[0] for c in ("r", "g", "b")]
    title = fig.suptitle("", fontsize=9)
    ee_track = np.array([s[0][-1] for s in scenes])
    scale = 0.12 * half

    def draw(j):
        origins, parents, R = scenes[j]
        line = _polyline(_segments(origins, parents))
        if planar:
            arm.set_data(line[:, 0], line[:, 1])
            dots.set_data(origins[:, 0], origins[:, 1])
            path_ee.set_data(ee_track[:j + 1, 0], ee_track[:j + 1, 1])
            if box is None:
                base.set_data(origins[:1, 0], origins[:1, 1])
            else:   # the box's outline in the plane: the hull of its corners
                from scipy.spatial import ConvexHull

                xy = boxes[j][:, :2]
                base.set_xy(xy[ConvexHull(xy).vertices])
            artists = [arm, dots, path_ee, base]
        else:
            arm.set_data_3d(line[:, 0], line[:, 1], line[:, 2])
            dots.set_data_3d(origins[:, 0], origins[:, 1], origins[:, 2])
            path_ee.set_data_3d(ee_track[:j + 1, 0], ee_track[:j + 1, 1], ee_track[:j + 1, 2])
            if box is None:
                base.set_data_3d(origins[:1, 0], origins[:1, 1], origins[:1, 2])
            else:   # the box's 12 edges, one polyline broken by NaN rows
                c = boxes[j]
                edges = _polyline(np.array([(c[a], c[b]) for a, b in BOX_EDGES]))
                base.set_data_3d(edges[:, 0], edges[:, 1], edges[:, 2])
            e = origins[-1]
            for a, ln in enumerate(triad):
                tip = e + scale * R[:, a]
                ln.set_data_3d([e[0], tip[0]], [e[1], tip[1]], [e[2], tip[2]])
            artists = [arm, dots, path_ee, base, *triad]
        t = result.t[k[j]]
        title.set_text(f"{label + '  ' if label else ''}{robot.name}  t = {t:6.2f} s")
        return [*artists, title]

    anim = FuncAnimation(fig, draw, frames=len(scenes), blit=False)
    path = Path(path)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=DPI)
    return path


def gif_bytes(frames: int) -> float:
    """Memory of the frames the GIF writer holds [bytes], for the budget."""
    return float(frames) * FRAME_PX[0] * FRAME_PX[1] * 4.0


__all__ = ["animate_run", "base_box", "box_corners", "frame_count", "gif_bytes", "link_points",
           "robot_of"]
