"""Joint-space PD control: tau = -Kp e - Kd e', with e = q - q_d.

No model: the baseline a computed-torque law improves on.
"""

from __future__ import annotations

from dataclasses import dataclass

from spacearm._jit import jit
from spacearm.controllers.base import CTRL_PD, PDGains


@dataclass(frozen=True)
class PD(PDGains):
    """PD control. ``kp`` [N m/rad], ``kd`` [N m s/rad], per joint."""

    kp: tuple[float, float] = (100.0, 100.0)
    kd: tuple[float, float] = (20.0, 20.0)

    code = CTRL_PD


@jit(inline="always")
def pd_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log):
    for i in range(2):
        e = y[i] - r[i]
        ed = y[2 + i] - r[2 + i]
        kp = cp[i]
        kd = cp[2 + i]
        tau[i] = -kp * e - kd * ed
        log[i] = ed + (kp / kd) * e if kd > 0.0 else ed
        log[2 + i] = kp
        log[4 + i] = kd
