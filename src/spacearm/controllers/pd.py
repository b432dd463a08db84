"""Joint-space PD control: tau = -Kp e - Kd e', with e = q - q_d.

No model: the baseline a computed-torque law improves on.
"""

from __future__ import annotations

from dataclasses import dataclass

from spacearm._jit import jit
from spacearm.controllers.base import PDGains, pd_errors


@jit(inline="always")
def pd_step(c, model, t, y, r, tau):
    n = tau.shape[0]
    for i in range(n):
        e, ed, kp, kd = pd_errors(c, y, r, n, i)
        tau[i] = -kp * e - kd * ed


@dataclass(frozen=True)
class PD(PDGains):
    """PD control. ``kp`` [N m/rad], ``kd`` [N m s/rad], per joint (or one
    number for every joint)."""

    kp: float | tuple[float, ...] = 100.0
    kd: float | tuple[float, ...] = 20.0

    step = pd_step
