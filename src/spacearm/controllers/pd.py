"""Joint-space PD control: tau = -Kp e - Kd e', with e = q - q_d.

No model: the baseline a computed-torque law improves on.
"""

from __future__ import annotations

from dataclasses import dataclass

from spacearm._jit import jit
from spacearm.controllers.base import (
    PD_HEAD,
    PD_KD,
    PD_KP,
    PD_LOG_HEAD,
    PL_KD,
    PL_KP,
    PL_S,
    PDGains,
)


@jit(inline="always")
def pd_step(c, model, t, y, r, tau):
    n = tau.shape[0]
    cp, log = c.params, c.log
    for i in range(n):
        e = y[i] - r[i]
        ed = y[n + i] - r[n + i]
        kp = cp[PD_HEAD + PD_KP * n + i]
        kd = cp[PD_HEAD + PD_KD * n + i]
        tau[i] = -kp * e - kd * ed
        log[PD_LOG_HEAD + PL_S * n + i] = ed + (kp / kd) * e if kd > 0.0 else ed
        log[PD_LOG_HEAD + PL_KP * n + i] = kp
        log[PD_LOG_HEAD + PL_KD * n + i] = kd


@dataclass(frozen=True)
class PD(PDGains):
    """PD control. ``kp`` [N m/rad], ``kd`` [N m s/rad], per joint (or one
    number for every joint)."""

    kp: float | tuple[float, ...] = 100.0
    kd: float | tuple[float, ...] = 20.0

    step = pd_step
