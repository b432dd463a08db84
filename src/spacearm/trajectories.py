"""Joint reference trajectories, each giving q_d, qd_d, qdd_d analytically.

Every trajectory maps an array of times ``t`` (N,) to three (N, n) arrays,
n its number of joints (:attr:`Trajectory.n_joints`; 1 when every per-joint
field is one number, which the simulator broadcasts to every joint).  The
simulator samples it once per control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm.validation import SpacearmError, check_joints, check_positive, check_real


class Trajectory:
    """Base: ``evaluate(t) -> (q_d, qd_d, qdd_d)``."""

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def __call__(self, t):
        return self.evaluate(t)

    @property
    def n_joints(self) -> int:
        return self.evaluate(np.zeros(1))[0].shape[1]


def _joints(*named) -> None:
    """Per-joint fields of one trajectory have one common length (or are one
    number); the first field that differs is named."""
    sizes = [(name, len(v)) for name, v in named if isinstance(v, tuple)]
    for name, size in sizes[1:]:
        if size != sizes[0][1]:
            raise SpacearmError(f"{name}: expected {sizes[0][1]} values (one per joint, as "
                                f"{sizes[0][0]}), got {size}")


def _times(t) -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise SpacearmError("t: expected a finite 1-D array of times")
    return t


@dataclass(frozen=True)
class Sine(Trajectory):
    """``q_d = offset + amplitude sin(2 pi t / period + phase)`` per joint.

    :meth:`paper` is section 4's reference read with the ``-pi/2`` as a phase
    inside the sine (the printed form mixes degrees and radians):
    ``q1d = 27.5 deg + 27.5 deg sin(2 pi t / 10 - pi/2)``, ``q2d`` likewise
    with 42.5 deg: both start at rest at 0 and swing to 55 and 85 deg.
    """

    offset: float | tuple[float, ...] = (0.0, 0.0)       # [rad]
    amplitude: float | tuple[float, ...] = (0.0, 0.0)    # [rad]
    period: float = 10.0                           # [s]
    phase: float = -math.pi / 2                    # [rad]

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", check_joints("offset", self.offset))
        object.__setattr__(self, "amplitude", check_joints("amplitude", self.amplitude))
        _joints(("offset", self.offset), ("amplitude", self.amplitude))
        object.__setattr__(self, "period", check_positive("period", self.period))
        object.__setattr__(self, "phase", check_real("phase", self.phase))

    @classmethod
    def paper(cls) -> Sine:
        a = (math.radians(55 / 2), math.radians(85 / 2))
        return cls(offset=a, amplitude=a, period=10.0, phase=-math.pi / 2)

    def evaluate(self, t):
        t = _times(t)[:, None]
        w = 2 * math.pi / self.period
        n = max(np.size(self.offset), np.size(self.amplitude))
        a = np.broadcast_to(np.asarray(self.amplitude, float), (n,))
        arg = w * t + self.phase
        sn = np.sin(arg)
        return (np.broadcast_to(np.asarray(self.offset, float), (n,)) + a * sn,
                a * w * np.cos(arg), -a * w * w * sn)


@dataclass(frozen=True)
class SetPoint(Trajectory):
    """A constant joint position [rad]."""

    q: float | tuple[float, ...] = (0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "q", check_joints("q", self.q))

    def evaluate(self, t):
        t = _times(t)
        z = np.zeros((t.size, np.size(self.q)))
        return np.asarray(self.q, float) + z, z.copy(), z.copy()


@dataclass(frozen=True)
class Quintic(Trajectory):
    """Rest-to-rest quintic segments through waypoints.

    Between waypoints k and k+1 (times ``times[k]``, ``times[k+1]``) the path is
    ``q_k + (q_{k+1} - q_k) (10 u^3 - 15 u^4 + 6 u^5)``, u the normalised time:
    zero velocity and acceleration at every waypoint.  Before the first time
    and after the last it holds the end waypoint.

    Parameters
    ----------
    times : sequence of float
        Strictly increasing waypoint times [s].
    waypoints : sequence of per-joint positions
        Joint positions [rad], one tuple per time, all of one length.
    """

    times: tuple[float, ...] = (0.0, 5.0, 10.0)
    waypoints: tuple[tuple[float, ...], ...] = ((0.0, 0.0), (0.96, 1.48), (0.0, 0.0))

    def __post_init__(self) -> None:
        times = tuple(check_real(f"times[{i}]", v) for i, v in enumerate(self.times))
        wps = tuple(tuple(float(x) for x in np.atleast_1d(check_joints(f"waypoints[{i}]", w)))
                    for i, w in enumerate(self.waypoints))
        _joints(*((f"waypoints[{i}]", w) for i, w in enumerate(wps)))
        if len(times) < 2 or len(times) != len(wps):
            raise SpacearmError(
                "waypoints: expected at least two waypoints, one per entry of times")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise SpacearmError("times: expected strictly increasing times")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "waypoints", wps)

    @classmethod
    def paper(cls) -> Quintic:
        """The polynomial experiment's default: 0 -> (55, 85) deg -> 0 over 10 s,
        the same swing as the sinusoid (the paper gives no coefficients)."""
        return cls(times=(0.0, 5.0, 10.0),
                   waypoints=((0.0, 0.0), (math.radians(55), math.radians(85)), (0.0, 0.0)))

    def evaluate(self, t):
        t = _times(t)
        T = np.asarray(self.times)
        W = np.asarray(self.waypoints)
        k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 2)
        h = (T[k + 1] - T[k])[:, None]
        u = np.clip((t - T[k])[:, None] / h, 0.0, 1.0)
        dq = W[k + 1] - W[k]
        inside = ((t >= T[0]) & (t <= T[-1]))[:, None]
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        sd = (30 * u**2 - 60 * u**3 + 30 * u**4) / h
        sdd = (60 * u - 180 * u**2 + 120 * u**3) / h**2
        return W[k] + dq * s, np.where(inside, dq * sd, 0.0), np.where(inside, dq * sdd, 0.0)


@dataclass(frozen=True)
class Tabulated(Trajectory):
    """A reference given as samples (linear interpolation; holds at the ends).

    Used for references planned elsewhere, such as the capture approach.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise SpacearmError("t: expected strictly increasing sample times")
        for name in ("q", "qd", "qdd"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[0] != t.size or not np.all(np.isfinite(a)):
                raise SpacearmError(f"{name}: expected finite values of shape ({t.size}, n)")
            object.__setattr__(self, name, a)
        for name in ("qd", "qdd"):
            if getattr(self, name).shape != self.q.shape:
                raise SpacearmError(f"{name}: expected the shape of q {self.q.shape}, got "
                                    f"{getattr(self, name).shape}")
        object.__setattr__(self, "t", t)

    def evaluate(self, t):
        t = _times(t)
        n = self.q.shape[1]
        return tuple(np.column_stack([np.interp(t, self.t, a[:, j]) for j in range(n)])
                     for a in (self.q, self.qd, self.qdd))


TRAJECTORIES = {"sine": Sine.paper, "poly": Quintic.paper, "setpoint": SetPoint}
