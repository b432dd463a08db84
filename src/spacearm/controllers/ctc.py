"""Computed torque control, paper eq. (18)-(23).

With e = q - q_d (eq. 4), eq. (23) reads
``tau = M(q) (qdd_d - Kd e' - Kp e) + C(q, qd) qd + G(q)``: the printed
``+`` signs assume e = q_d - q, and the trailing ``qd`` of eq. (21) is a typo
(h is already a torque).  M, C, G are the controller's nominal model, not the
plant's: a model error leaves the residual delta of eq. (37)-(39).
"""

from __future__ import annotations

from dataclasses import dataclass

from spacearm._jit import jit
from spacearm.controllers.base import CTRL_CTC, PDGains
from spacearm.models.compiled import CTRL_WORK, joint_model_terms


@dataclass(frozen=True)
class CTC(PDGains):
    """Computed torque control.

    Parameters
    ----------
    kp, kd : (float, float)
        Error-dynamics gains [1/s^2], [1/s]: ``e'' + Kd e' + Kp e = 0``.
        The paper's section 4 value is Kp = Kd = 12.5 (not the critically
        damped Kd = 2 sqrt(Kp) of section 3.2).
    """

    kp: tuple[float, float] = (12.5, 12.5)
    kd: tuple[float, float] = (12.5, 12.5)

    code = CTRL_CTC


@jit(inline="always")
def ctc_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log):
    joint_model_terms(model, mp, y[0], y[1], y[2], y[3], work, M, C, G)
    v = work[CTRL_WORK:CTRL_WORK + 2]
    for i in range(2):
        e = y[i] - r[i]
        ed = y[2 + i] - r[2 + i]
        kp = cp[i]
        kd = cp[2 + i]
        v[i] = r[4 + i] - kd * ed - kp * e  # eq. (22)-(23)
        log[i] = ed + (kp / kd) * e if kd > 0.0 else ed
        log[2 + i] = kp
        log[4 + i] = kd
    for i in range(2):
        tau[i] = (M[i, 0] * v[0] + M[i, 1] * v[1]
                  + C[i, 0] * y[2] + C[i, 1] * y[3] + G[i])  # eq. (23)
