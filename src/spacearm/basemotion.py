"""The floating base made visible: its pose, rates and the system's momentum
along a run, as columns (``timeseries.csv``), a figure (``base.png``) and two
metrics (``metrics.json``).

Columns, after the joints' (:func:`columns`):

* planar base: ``x0, y0`` [m], ``th0`` [rad] (yaw), ``xd0, yd0`` [m/s],
  ``thd0`` [rad/s];
* free base: ``x0, y0, z0`` [m], the attitude as the unit quaternion
  ``qx0, qy0, qz0, qw0`` (scalar last, Pinocchio's) and as roll-pitch-yaw
  ``roll0, pitch0, yaw0`` [rad] (``R = Rz(yaw) Ry(pitch) Rx(roll)``), the
  rates ``vx0, vy0, vz0`` [m/s] and ``wx0, wy0, wz0`` [rad/s] in the base
  frame (Pinocchio's local velocity);
* both: the whole system's linear momentum ``Px, Py, Pz`` [kg m/s] and its
  angular momentum about the world origin ``Lx, Ly, Lz`` [kg m^2/s], world
  axes.  With no external force (no gravity, no disturbance on the base) both
  are constant: their drift measures the integrator's error.

Metrics (:class:`RunningBase`): ``base_attitude_peak`` the largest rotation of
the base from its start attitude [rad] (and ``_deg``), and
``momentum_drift_linear`` / ``momentum_drift_angular`` the largest
``|P(t) - P(0)|``, ``|L(t) - L(0)|`` over the run.
"""

from __future__ import annotations

import math

import numpy as np

MOMENTUM = ("Px", "Py", "Pz", "Lx", "Ly", "Lz")
UNITS = {"x0": "m", "y0": "m", "z0": "m", "th0": "rad", "xd0": "m/s", "yd0": "m/s",
         "thd0": "rad/s", "qx0": "1", "qy0": "1", "qz0": "1", "qw0": "1", "roll0": "rad",
         "pitch0": "rad", "yaw0": "rad", "vx0": "m/s", "vy0": "m/s", "vz0": "m/s",
         "wx0": "rad/s", "wy0": "rad/s", "wz0": "rad/s", "Px": "kg m/s", "Py": "kg m/s",
         "Pz": "kg m/s", "Lx": "kg m^2/s", "Ly": "kg m^2/s", "Lz": "kg m^2/s"}


def floating(plant) -> bool:
    bt = getattr(plant, "base_type", None)
    return bool(bt is not None and bt.floating)


def columns(plant) -> tuple[str, ...]:
    """The base columns of ``plant``'s time series (none on a fixed base)."""
    if not floating(plant):
        return ()
    bt = plant.base_type
    pose = bt.coordinates
    if bt.name == "free":
        pose = (*pose, "roll0", "pitch0", "yaw0")
    return (*pose, *bt.rates, *MOMENTUM)


def rpy(quat: np.ndarray) -> np.ndarray:
    """(N, 3) roll, pitch, yaw [rad] of (N, 4) unit quaternions (x, y, z, w)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(quat).as_euler("ZYX")[:, ::-1]


def momentum(plant, x: np.ndarray) -> np.ndarray:
    """(N, 6) linear [kg m/s] and angular [kg m^2/s] momentum (world axes,
    about the world origin) along the states ``x`` (N, state_size)."""
    x = np.atleast_2d(x)
    nq = plant.nq
    out = np.empty((x.shape[0], 6))
    for k in range(x.shape[0]):
        P, L = plant.momentum(x[k, :nq], x[k, nq:])
        out[k, :3], out[k, 3:] = P, L
    return out


def rows(plant, x: np.ndarray) -> np.ndarray:
    """The base columns (:func:`columns`) along the states ``x`` (N, state_size)."""
    x = np.atleast_2d(x)
    bt = plant.base_type
    qb = x[:, :bt.nq]
    vb = x[:, plant.nq:plant.nq + bt.nv]
    parts = [qb]
    if bt.name == "free":
        parts.append(rpy(qb[:, 3:7]))
    return np.hstack(parts + [vb, momentum(plant, x)])


class RunningBase:
    """The base's metrics over a run fed window by window (states ``x``)."""

    def __init__(self, plant):
        self.plant = plant
        self.first = None
        self.peak = 0.0
        self.drift = np.zeros(2)

    def add(self, x: np.ndarray, base_rows: np.ndarray | None = None) -> None:
        if x.shape[0] == 0:
            return
        plant, bt = self.plant, self.plant.base_type
        h = momentum(plant, x) if base_rows is None else base_rows[:, -6:]
        if self.first is None:
            self.first = (x[0, :bt.nq].copy(), h[0].copy())
        q_ref, h0 = self.first
        for k in range(x.shape[0]):
            self.peak = max(self.peak, abs(bt.attitude(x[k, :bt.nq], q_ref)))
        d = h - h0
        self.drift = np.maximum(self.drift, [np.linalg.norm(d[:, :3], axis=1).max(),
                                             np.linalg.norm(d[:, 3:], axis=1).max()])

    def metrics(self) -> dict:
        return {"base_attitude_peak": self.peak, "base_attitude_peak_deg": math.degrees(self.peak),
                "momentum_drift_linear": float(self.drift[0]),
                "momentum_drift_angular": float(self.drift[1])}


def plot_base(result, label: str = ""):
    """``base.png``: the base's position, attitude and the system's momentum
    over a run (a floating base only); returns the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plant = result.plant
    names = columns(plant)
    data = rows(plant, result.x)
    col = {n: data[:, i] for i, n in enumerate(names)}
    t = result.t
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    free = plant.base_type.name == "free"
    for n in ("x0", "y0", "z0") if free else ("x0", "y0"):
        axes[0].plot(t, col[n], label=n[0])
    axes[0].set_ylabel("base position [m]")
    for n in ("roll0", "pitch0", "yaw0") if free else ("th0",):
        axes[1].plot(t, np.degrees(col[n]), label=n[:-1] if free else "yaw")
    axes[1].set_ylabel("base attitude [deg]")
    h = data[:, -6:]
    drift = h - h[:1]
    for i, n in enumerate(MOMENTUM):
        axes[2].plot(t, drift[:, i], label=f"{n} - {n}(0)",
                     ls="-" if i < 3 else "--")
    axes[2].set_ylabel("momentum change\n[kg m/s], [kg m²/s]")
    axes[2].set_xlabel("t [s]")
    p0, l0 = h[0, :3], h[0, 3:]
    axes[2].set_title(f"P(0) = [{', '.join(f'{v:.3g}' for v in p0)}] kg m/s, "
                      f"L(0) = [{', '.join(f'{v:.3g}' for v in l0)}] kg m²/s", fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncol=3, loc="best")
    fig.suptitle(f"{plant.name}: the {plant.base_type.name} base"
                 + (f" ({label})" if label else ""))
    fig.tight_layout()
    return fig
