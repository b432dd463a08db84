"""Figures of the capture mission: the animation and the plots.

Built on :class:`matplotlib.figure.Figure` (no pyplot, no GUI), in the style
of :mod:`spacearm.plots` (one colour per controller, the reference black and
dashed, angles in degrees).  The capture instant is a vertical grey line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from spacearm import plots
from spacearm.mission.planning import chain_to, task_dims
from spacearm.mission.run import ControllerRun, Mission, base_attitude, base_rate, relative_rate

DEG = 180.0 / math.pi
CAPTURE_LINE = {"color": "0.45", "linestyle": ":", "linewidth": 1.2}


def _label(name: str) -> str:
    return name.upper()


def _colors(names) -> list[str]:
    return plots.colors_for([n for n in names])


def _panels(n: int, title: str | None = None) -> tuple[Figure, list]:
    fig = Figure(figsize=(plots.PANEL_SIZE[0], plots.PANEL_SIZE[1] * n + 0.4),
                 layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0].tolist()
    if title:
        fig.suptitle(title)
    return fig, axes


def _finish(fig: Figure, axes, t_c: float, ylabels) -> Figure:
    for a, yl in zip(axes, ylabels):
        a.axvline(t_c, **CAPTURE_LINE)
        a.set_ylabel(yl)
        a.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    handles, _ = axes[0].get_legend_handles_labels()
    if handles:
        axes[0].legend(loc="best", fontsize="small", framealpha=0.8)
    return fig


def _per_joint(axes, mission: Mission, signal, scale: float = 1.0) -> list[str]:
    """Draw ``signal(series)`` (N, 2) of every controller's run, one panel per
    joint; returns the controller names in drawing order."""
    names = list(mission.runs)
    for name, color in zip(names, _colors(names)):
        values = signal(mission.runs[name].series())
        t = mission.runs[name].series()["t"]
        for j, a in enumerate(axes):
            a.plot(t, plots.finite(values[:, j] * scale), color=color, lw=plots.LINEWIDTH,
                   label=_label(name))
    return names


def _n(mission: Mission) -> int:
    return mission.scenario.plant.n_joints


def plot_joints(mission: Mission) -> Figure:
    """Joint angles against the reference (approach, then stow)."""
    n = _n(mission)
    fig, axes = _panels(n, "joint angles (capture at the dotted line)")
    names = _per_joint(axes, mission, lambda s: s["q"], DEG)
    s = mission.runs[names[0]].series()
    for j, a in enumerate(axes):
        a.plot(s["t"], plots.finite(s["q_ref"][:, j] * DEG), **plots.REFERENCE)
        a.set_title(f"joint {j + 1}", fontsize="medium")
    return _finish(fig, axes, mission.scenario.t_capture, ["q [deg]"] * n)


def plot_errors(mission: Mission) -> Figure:
    """Tracking error e = q - q_ref per joint."""
    n = _n(mission)
    fig, axes = _panels(n, "tracking error e = q - q_ref")
    names = list(mission.runs)
    for name, color in zip(names, _colors(names)):
        s = mission.runs[name].series()
        e = s["q"] - s["q_ref"]
        for j, a in enumerate(axes):
            a.plot(s["t"], plots.finite(e[:, j] * DEG), color=color, lw=plots.LINEWIDTH,
                   label=_label(name))
            a.set_title(f"joint {j + 1}", fontsize="medium")
    return _finish(fig, axes, mission.scenario.t_capture, ["e [deg]"] * n)


def _ee_track(mission: Mission, run: ControllerRun, stride: int):
    r = run.approach
    idx = np.unique(np.r_[np.arange(0, r.t.size, stride), r.t.size - 1])
    sc = mission.scenario
    plant = sc.plant
    nq, d = plant.nq, task_dims(plant)
    t = r.t[idx]
    pos = np.array([plant.frame_pose(x[:nq], sc.gripper)[:d, 3] for x in r.x[idx]])
    vel = np.array([plant.jacobian(x[:nq], sc.gripper)[:d] @ x[nq:] for x in r.x[idx]])
    g, vg, _ = (a[..., :d] for a in sc.debris.grasp_point_3d(t))
    return t, pos, vel, g, vg


def _every(n: int, points: int = 600) -> np.ndarray:
    """About ``points`` sample indices of n, the last included."""
    return np.unique(np.r_[np.arange(0, n, max(1, n // points)), n - 1])


def plot_capture(mission: Mission) -> Figure:
    """End effector to grasp point during the approach: distance, relative speed."""
    fig, axes = _panels(2, "approach: end effector vs grasp point")
    names = list(mission.runs)
    n = mission.runs[names[0]].approach.t.size
    stride = max(1, n // 600)
    for name, color in zip(names, _colors(names)):
        t, pos, vel, g, vg = _ee_track(mission, mission.runs[name], stride)
        dist = np.maximum(np.linalg.norm(pos - g, axis=1), 1e-9)
        speed = np.maximum(np.linalg.norm(vel - vg, axis=1), 1e-9)
        axes[0].semilogy(t, plots.finite(dist), color=color,
                         lw=plots.LINEWIDTH, label=_label(name))
        axes[1].semilogy(t, plots.finite(speed), color=color,
                         lw=plots.LINEWIDTH, label=_label(name))
    sc = mission.scenario
    axes[0].axhline(sc.tol_pos, color="0.3", ls="--", lw=1, label="gripper tolerance")
    axes[1].axhline(sc.tol_vel, color="0.3", ls="--", lw=1)
    axes[0].axhline(0.01, color="0.6", ls="-.", lw=1, label="1 cm (1 cm/s)")
    axes[1].axhline(0.01, color="0.6", ls="-.", lw=1)
    return _finish(fig, axes, sc.t_capture, ["distance [m]", "relative speed [m/s]"])


def plot_torques(mission: Mission) -> Figure:
    """Applied torque per joint with the drive limits."""
    n = _n(mission)
    fig, axes = _panels(n, "joint torques")
    names = _per_joint(axes, mission, lambda s: s["tau"])
    for j, a in enumerate(axes):
        lim = mission.scenario.actuator.limit(j, n)
        if math.isfinite(lim):
            a.axhline(lim, color="0.3", ls="--", lw=1, label="limit" if j == 0 else None)
            a.axhline(-lim, color="0.3", ls="--", lw=1)
            peak = max(np.nanmax(np.abs(plots.finite(mission.runs[n].series()["tau"][:, j])),
                                  initial=0.0) for n in names)
            a.set_ylim(-1.15 * max(min(lim, 3 * peak), peak), 1.15 * max(min(lim, 3 * peak),
                                                                        peak))
        a.set_title(f"joint {j + 1}", fontsize="medium")
    return _finish(fig, axes, mission.scenario.t_capture, ["tau [N m]"] * n)


def plot_base(mission: Mission) -> Figure:
    """Base attitude and the debris' rotation rate relative to the base."""
    fig, axes = _panels(2, "base attitude and the tumble relative to the chaser")
    names = list(mission.runs)
    sc = mission.scenario
    spin = sc.debris.spin
    for name, color in zip(names, _colors(names)):
        run = mission.runs[name]
        s = run.series()
        axes[0].plot(s["t"], plots.finite(base_attitude(sc.plant, s["x"], s["x"][0]) * DEG),
                     color=color, lw=plots.LINEWIDTH, label=_label(name))
        r1 = run.approach
        k1 = _every(r1.t.size)
        axes[1].plot(r1.t[k1], plots.finite(np.array([spin - base_rate(sc.plant, x)
                                                      for x in r1.x[k1]]) * DEG),
                     color=color, lw=plots.LINEWIDTH, label=_label(name))
        if run.stow is not None:
            r2 = run.stow
            k2 = _every(r2.t.size)
            rate = np.array([relative_rate(run.impact.plant, sc.gripper, x) for x in r2.x[k2]])
            axes[1].plot(r2.t[k2], plots.finite(rate * DEG), color=color, lw=plots.LINEWIDTH)
    return _finish(fig, axes, mission.scenario.t_capture,
                   ["base attitude [deg]", "debris rate rel. base [deg/s]"])


def plot_sweep(mission: Mission) -> Figure | None:
    """The debris-mass sweep: settling time, largest error, peak torque."""
    sweeps = {n: r.sweep for n, r in mission.runs.items() if r.sweep}
    if not sweeps:
        return None
    fig = Figure(figsize=(plots.PANEL_SIZE[0], 2.4 * 3 + 0.4), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    fig.suptitle("debris-mass sweep (stabilisation phase; hollow: failed)")
    for (name, rows), color in zip(sweeps.items(), _colors(list(sweeps))):
        m = np.array([r["debris_mass_kg"] for r in rows])
        ok = np.array([r["success"] for r in rows])
        st = np.array([np.nan if r["settling_time_overall_s"] is None
                       else r["settling_time_overall_s"] for r in rows])
        err = np.array([max(r["max_abs_error_deg"]) for r in rows])
        tq = np.array([max(r["peak_torque_Nm"]) for r in rows])
        for a, y in zip(axes, (st, err, tq)):
            a.plot(m, y, color=color, lw=plots.LINEWIDTH, label=_label(name))
            a.scatter(m[ok], y[ok], color=color, s=18, zorder=3)
            a.scatter(m[~ok], y[~ok], facecolors="none", edgecolors=color, s=30, zorder=3)
    for a, yl in zip(axes, ("settling time [s]", "max |e| [deg]", "peak |tau| [N m]")):
        a.set_ylabel(yl)
        a.grid(True, alpha=0.3)
    axes[-1].set_xlabel("debris mass [kg]")
    axes[0].legend(loc="best", fontsize="small")
    return fig


def save_plots(mission: Mission, folder: Path, dpi: int = 90) -> list[Path]:
    """Write every plot as PNG into ``folder``; returns the paths."""
    out = []
    for name, fn in (("joints", plot_joints), ("errors", plot_errors),
                     ("capture", plot_capture), ("torques", plot_torques),
                     ("base", plot_base), ("sweep", plot_sweep)):
        fig = fn(mission)
        if fig is not None:
            out.append(plots.save(fig, Path(folder) / f"{name}.png", dpi=dpi))
    return out


# -- animation --------------------------------------------------------------------------

def base_outline(plant, q: np.ndarray, half: float) -> np.ndarray:
    """The base drawn as a square of side 2 half about its frame, in the x-y plane."""
    corners = np.array([[-half, -half, 0.0, 1.0], [half, -half, 0.0, 1.0],
                        [half, half, 0.0, 1.0], [-half, half, 0.0, 1.0]])
    T = plant.frame_pose(q, plant.link_names[0])
    return (corners @ T.T)[:, :2]


def _yaw(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


def _scene(mission: Mission, run: ControllerRun, t_frames: np.ndarray):
    """Per frame: base corners (4, 2), arm points (joints then gripper, in the
    x-y plane), debris centre (2,), spoke end (2,), captured flag."""
    sc = mission.scenario
    s = run.series()
    t = s["t"]
    x = s["x"]
    n1 = run.approach.t.size
    plant = sc.plant
    nq = plant.nq
    chain = chain_to(plant, sc.gripper)
    q0 = x[0, :nq]
    root = plant.frame_pose(q0, plant.link_names[0])
    shoulder = np.linalg.inv(root) @ plant.frame_pose(q0, chain[0])[:, 3]
    half = max(0.3, float(np.max(np.abs(shoulder[:2]))))
    frames = []
    if run.impact is not None:
        xm = run.impact.x_minus
        rel = float(sc.debris.angle_at(sc.t_capture)) - _yaw(plant.frame_pose(xm[:nq],
                                                                              sc.gripper))
        offset = np.append(run.impact.payload.offset, 1.0)
    for tf in t_frames:
        after = run.stow is not None and tf > sc.t_capture + 1e-12
        if after:
            k = n1 + int(np.clip(np.searchsorted(t[n1:], tf), 0, t.size - n1 - 1))
        else:
            k = int(np.clip(np.searchsorted(t[:n1], tf), 0, n1 - 1))
        qk = x[k, :nq]
        base = base_outline(plant, qk, half)
        arm = np.array([plant.frame_pose(qk, link)[:2, 3] for link in (*chain, sc.gripper)])
        if after:
            Tg = plant.frame_pose(qk, sc.gripper)
            c = (Tg @ offset)[:2]
            phi = _yaw(Tg) + rel
        else:
            c = sc.debris.centre_at(t[k])
            phi = float(sc.debris.angle_at(t[k]))
        spoke = c + sc.debris.radius * np.array([math.cos(phi), math.sin(phi)])
        frames.append((t[k], base, arm, c, spoke, after))
    return frames


def _frames(mission: Mission, name: str, frames: int):
    sc = mission.scenario
    run = mission.runs[name]
    t_end = float(run.series()["t"][-1])
    t_frames = np.linspace(0.0, t_end, frames)
    if run.impact is not None and t_end > sc.t_capture:
        k = int(np.argmin(np.abs(t_frames - sc.t_capture)))
        t_frames[k] = sc.t_capture          # one frame at the grasp itself
    scene = _scene(mission, run, t_frames)
    r = sc.debris.radius
    pts = np.vstack([np.vstack([f[1], f[2], f[3] + r, f[3] - r]) for f in scene]
                    + [mission.plan.ee_path[:, :2]])
    pts = plots.finite(pts, 1e6)  # a run that diverged: draw the scene it had
    lo = np.nanmin(pts, axis=0) - 0.25
    hi = np.nanmax(pts, axis=0) + 0.25
    return scene, lo, hi


def gif_size(mission: Mission, name: str, frames: int = 100,
             px_per_m: float = 120.0) -> tuple[int, int]:
    """Width and height [px] of :func:`animate`'s frames, before drawing any."""
    _, lo, hi = _frames(mission, name, frames)
    w, h = (hi - lo) * px_per_m
    return int(math.ceil(w)), int(math.ceil(h))


def animate(mission: Mission, name: str, path: Path, *, frames: int = 100,
            px_per_m: float = 120.0, fps: float = 10.0) -> Path:
    """GIF of base, arm and debris over the mission of controller ``name``."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    sc = mission.scenario
    run = mission.runs[name]
    s = run.series()
    scene, lo, hi = _frames(mission, name, frames)
    r = sc.debris.radius
    size_px = (hi - lo) * px_per_m
    dpi = 100
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    color = plots.colors_for([name])[0]
    # no anti-aliasing: a handful of flat colours keeps the GIF small
    aa = {"antialiased": False}
    ax.plot(*mission.plan.ee_path[:, :2].T, color="0.6", lw=1, ls="--", **aa)
    base = Polygon(scene[0][1], closed=True, fc="#c9d6e3", ec="#34495e", lw=1.5, **aa)
    ax.add_patch(base)
    (arm_line,) = ax.plot([], [], color=color, lw=3, solid_capstyle="round", **aa)
    (joints,) = ax.plot([], [], "o", color="black", ms=4, **aa)
    debris = Circle(scene[0][3], r, fc="#f0c27b", ec="#8a5a00", lw=1.5, **aa)
    ax.add_patch(debris)
    (spoke,) = ax.plot([], [], color="#8a5a00", lw=2, **aa)
    (grasp,) = ax.plot([], [], "o", color="#8a5a00", ms=5, mfc="white", **aa)
    com = sc.plant.center_of_mass(s["x"][0, :sc.plant.nq])[:2]
    ax.plot(*com, "+", color="0.4", ms=8, **aa)
    text = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9,
                   antialiased=False)

    def draw(i):
        tk, b, a, c, sp, after = scene[i]
        base.set_xy(b)
        arm_line.set_data(a[:, 0], a[:, 1])
        joints.set_data(a[:-1, 0], a[:-1, 1])
        debris.set_center(c)
        spoke.set_data([c[0], sp[0]], [c[1], sp[1]])
        grasp.set_data([sp[0]], [sp[1]])
        if not after:
            phase = "approach" if tk < sc.t_capture - 1e-9 else "grasp"
        else:
            phase = ("captured, stowing" if tk < sc.t_capture + sc.stow_duration - 1e-9
                     else "captured, holding the stow pose")
        text.set_text(f"{_label(name)}  t = {tk:5.1f} s  {phase}")
        return base, arm_line, joints, debris, spoke, grasp, text

    anim = FuncAnimation(fig, draw, frames=len(scene), blit=False)
    path = Path(path)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    return path


__all__ = ["animate", "gif_size", "plot_base", "plot_capture", "plot_errors", "plot_joints",
           "plot_sweep", "plot_torques", "save_plots"]
