"""A constant joint position."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm.fields import Field
from spacearm.trajectories.base import Trajectory, TrajectoryType, _times, si
from spacearm.validation import check_joints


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



SETPOINT = TrajectoryType(
    "setpoint", {"q_deg": Field("joints", (45.0, 45.0), other_n=10.0,
                                doc="[deg] (revolute joints only)"),
                 "q": Field("joints", doc="[rad or m per joint type] (instead of q_deg)")},
    lambda t: SetPoint(q=tuple(si(t, "q"))), "a constant joint position")
