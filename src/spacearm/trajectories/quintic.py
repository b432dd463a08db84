"""Rest-to-rest quintic segments: the paper's polynomial tracking experiment."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm.fields import Field
from spacearm.trajectories.base import Trajectory, TrajectoryType, _joints, _times, si
from spacearm.validation import SpacearmError, check_joints, check_real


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



def _build(t: dict) -> Quintic:
    key = "waypoints" if t.get("waypoints") is not None else "waypoints_deg"
    if len(t["times"]) != len(t[key]):
        raise SpacearmError(f"times and {key} must have the same length")
    return Quintic(times=t["times"], waypoints=tuple(tuple(w) for w in si(t, "waypoints")))


POLY = TrajectoryType(
    "poly", {
        "times": Field("floats", (0.0, 5.0, 10.0), doc="waypoint times [s]"),
        "waypoints_deg": Field("points", ((0.0, 0.0), (55.0, 85.0), (0.0, 0.0)),
                               other_n=(0.0, 30.0, 0.0),
                               doc="[deg], one per time (revolute joints only)"),
        "waypoints": Field("points", doc="[rad or m per joint type], one per time (instead "
                                         "of waypoints_deg)"),
    }, _build, "rest-to-rest quintic segments through waypoints")
