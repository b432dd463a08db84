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
from spacearm.controllers.base import PDGains, pd_errors
from spacearm.models.backends import model_torque


@jit(inline="always")
def ctc_step(c, model, t, y, r, tau):
    n = tau.shape[0]
    v = c.work[0:n]
    for i in range(n):
        e, ed, kp, kd = pd_errors(c, y, r, n, i)
        v[i] = r[2 * n + i] - kd * ed - kp * e  # eq. (22)-(23)
    model_torque(model, y[0:n], y[n:2 * n], v, y[n:2 * n], tau)  # eq. (23)


@dataclass(frozen=True)
class CTC(PDGains):
    """Computed torque control.

    Parameters
    ----------
    kp, kd : float or one per joint
        Error-dynamics gains [1/s^2], [1/s]: ``e'' + Kd e' + Kp e = 0``.
        The paper's section 4 value is Kp = Kd = 12.5 (not the critically
        damped Kd = 2 sqrt(Kp) of section 3.2).
    """

    kp: float | tuple[float, ...] = 12.5
    kd: float | tuple[float, ...] = 12.5

    step = ctc_step
