"""Joint-space PD control: tau = -Kp e - Kd e', with e = q - q_d.

No model: the baseline a computed-torque law improves on.
"""

from __future__ import annotations

from dataclasses import dataclass

from spacearm._jit import jit
from spacearm.controllers.base import L_KD, L_KP, L_S, LOG_HEAD, PD_HEAD, PD_KD, PD_KP, PDGains


@jit(inline="always")
def pd_step(cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log):
    n = tau.shape[0]
    for i in range(n):
        e = y[i] - r[i]
        ed = y[n + i] - r[n + i]
        kp = cp[PD_HEAD + PD_KP * n + i]
        kd = cp[PD_HEAD + PD_KD * n + i]
        tau[i] = -kp * e - kd * ed
        log[LOG_HEAD + L_S * n + i] = ed + (kp / kd) * e if kd > 0.0 else ed
        log[LOG_HEAD + L_KP * n + i] = kp
        log[LOG_HEAD + L_KD * n + i] = kd


@dataclass(frozen=True)
class PD(PDGains):
    """PD control. ``kp`` [N m/rad], ``kd`` [N m s/rad], per joint (or one
    number for every joint)."""

    kp: float | tuple[float, ...] = 100.0
    kd: float | tuple[float, ...] = 20.0

    step = pd_step
