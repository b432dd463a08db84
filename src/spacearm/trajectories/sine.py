"""A sinusoid per joint: the paper's sinusoidal tracking experiment (section 4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm.fields import Field
from spacearm.trajectories.base import Trajectory, TrajectoryType, _joints, _times, si
from spacearm.validation import check_joints, check_positive, check_real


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



def _build(t: dict) -> Sine:
    return Sine(offset=tuple(si(t, "offset")), amplitude=tuple(si(t, "amplitude")),
                period=t["period"],
                phase=t["phase"])


SINE = TrajectoryType(
    "sine", {
        "offset_deg": Field("joints", (27.5, 42.5), other_n=0.0,
                            doc="[deg] (revolute joints only)"),
        "amplitude_deg": Field("joints", (27.5, 42.5), other_n=10.0,
                               doc="[deg] (revolute joints only)"),
        "offset": Field("joints", doc="[rad or m per joint type] (instead of offset_deg)"),
        "amplitude": Field("joints", doc="[rad or m per joint type] (instead of "
                                         "amplitude_deg)"),
        "period": Field("float", 10.0, lo=0.0, lo_open=True, doc="[s]"),
        "phase": Field("float", -math.pi / 2, doc="[rad]"),
    }, _build, "q_d = offset + amplitude sin(2 pi t / period + phase)")
