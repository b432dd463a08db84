"""A trajectory type added as a user would: this one file and one ``register``
call, no other file of the package edited.

q_d = q0 + rate * t per joint (a constant-rate ramp, from rest at t < 0 no:
the ramp starts at t = 0 with its rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm.fields import Field
from spacearm.trajectories import Trajectory, TrajectoryType, register
from spacearm.validation import check_joints


@dataclass(frozen=True)
class Ramp(Trajectory):
    q0: float | tuple[float, ...] = 0.0     # [rad]
    rate: float | tuple[float, ...] = 0.1   # [rad/s]

    def __post_init__(self) -> None:
        object.__setattr__(self, "q0", check_joints("q0", self.q0))
        object.__setattr__(self, "rate", check_joints("rate", self.rate))

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, float))[:, None]
        n = max(np.size(self.q0), np.size(self.rate))
        q0 = np.broadcast_to(np.asarray(self.q0, float), (n,))
        w = np.broadcast_to(np.asarray(self.rate, float), (n,))
        z = np.zeros((t.shape[0], n))
        return q0 + w * t, w + z, z.copy()


RAMP = register(TrajectoryType(
    "ramp", {"q0_deg": Field("joints", 0.0, doc="[deg]"),
             "rate_deg_s": Field("joints", 5.0, lo=-1e3, hi=1e3, doc="[deg/s]")},
    lambda t: Ramp(q0=tuple(np.radians(t["q0_deg"])), rate=tuple(np.radians(t["rate_deg_s"]))),
    "a constant-rate ramp"))
