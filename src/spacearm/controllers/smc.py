"""Sliding mode control, paper eq. (4)-(17).

``s = Lambda e + e'`` (eq. 7), ``qd_r = qd_d - Lambda e`` (eq. 8),
``qdd_r = qdd_d - Lambda e'`` (eq. 9) and (eq. 17)
``tau = M qdd_r + C qd_r + G + Td_hat - alpha f(s) - A s``.

The paper's switching function is ``sin(s)``; ``f`` is selectable (sign,
saturation with a boundary layer, tanh, sin).  ``Td_hat`` is the
controller's *estimate* of the disturbance (default 0): a real controller
does not know the true T_d; the robust terms must cover it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm._jit import jit
from spacearm.controllers.base import Controller, gains, logged, switch, switching_code
from spacearm.layout import Layout
from spacearm.models.backends import model_torque
from spacearm.validation import check_joints, check_positive

PARAMS = Layout("smc", head=(("switching", 1), ("phi", 1)),
                joint=("lam", "A", "alpha", "td_hat"))
P_HEAD, P_SWITCHING, P_PHI, P_LAM, P_A, P_ALPHA, P_TD_HAT = PARAMS.constants()
SMC_LOG = logged("smc", s=("rad/s", "sliding variable s = Lambda e + e' (eq. 7)"),
             lam=("1/s", "sliding-surface slope Lambda"),
             tau_sw=("N m", "robust sliding torque -alpha f(s) - A s (eq. 17)"))
L_HEAD, L_S, L_LAM, L_TAU_SW = SMC_LOG.constants()
# the step's scratch: the sliding reference rate and acceleration, the sliding torque
WORK = Layout("smc work", joint=("vr", "ar", "sw"))
W_HEAD, W_VR, W_AR, W_SW = WORK.constants()


@jit(inline="always")
def smc_step(c, model, t, y, r, tau):
    n = tau.shape[0]
    cp, cw, log = c.params, c.work, c.log
    kind = int(cp[P_SWITCHING])
    phi = cp[P_PHI]
    vr = cw[W_HEAD + W_VR * n:W_HEAD + (W_VR + 1) * n]
    ar = cw[W_HEAD + W_AR * n:W_HEAD + (W_AR + 1) * n]
    sw = cw[W_HEAD + W_SW * n:W_HEAD + (W_SW + 1) * n]
    for i in range(n):
        lam = cp[P_HEAD + P_LAM * n + i]
        e = y[i] - r[i]                       # eq. (4)
        ed = y[n + i] - r[n + i]              # eq. (5)
        s = lam * e + ed                      # eq. (7)
        vr[i] = r[n + i] - lam * e            # eq. (8)
        ar[i] = r[2 * n + i] - lam * ed       # eq. (9)
        sw[i] = (-cp[P_HEAD + P_ALPHA * n + i] * switch(kind, s, phi)
                 - cp[P_HEAD + P_A * n + i] * s)
        log[L_HEAD + L_S * n + i] = s
        log[L_HEAD + L_LAM * n + i] = lam
        log[L_HEAD + L_TAU_SW * n + i] = sw[i]
    model_torque(model, y[0:n], y[n:2 * n], ar, vr, tau)
    for i in range(n):
        tau[i] = tau[i] + cp[P_HEAD + P_TD_HAT * n + i] + sw[i]  # eq. (17)


@dataclass(frozen=True)
class SMC(Controller):
    """Sliding mode control.

    Parameters
    ----------
    lam : float or one per joint
        Sliding-surface slope Lambda [1/s].
    A : float or one per joint
        Linear reaching gain [N m s/rad] (paper: A = [12.5, 15]; default 12.5
        for every joint).
    alpha : float or one per joint
        Switching gain [N m] (paper: alpha = [0.05, 0.05]).
    switching : str
        ``sign``, ``sat``, ``tanh`` or ``sin`` (paper).
    phi : float
        Boundary-layer width of ``sat`` and ``tanh`` [rad/s].
    td_hat : float or one per joint
        Disturbance estimate fed forward [N m].
    """

    lam: float | tuple[float, ...] = 5.0
    A: float | tuple[float, ...] = 12.5
    alpha: float | tuple[float, ...] = 0.05
    switching: str = "sin"
    phi: float = 0.05
    td_hat: float | tuple[float, ...] = 0.0

    step = smc_step
    LOG = SMC_LOG
    JOINT_FIELDS = ("lam", "A", "alpha", "td_hat")

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", gains("lam", self.lam, positive=True))
        object.__setattr__(self, "A", gains("A", self.A))
        object.__setattr__(self, "alpha", gains("alpha", self.alpha))
        switching_code(self.switching)
        object.__setattr__(self, "phi", check_positive("phi", self.phi))
        object.__setattr__(self, "td_hat", check_joints("td_hat", self.td_hat))
        super().__post_init__()

    def work_size(self) -> int:
        return WORK.size(self.n_joints)

    def params_vector(self) -> np.ndarray:
        return PARAMS.pack(self.n_joints, switching=switching_code(self.switching),
                           phi=self.phi, lam=self.lam, A=self.A, alpha=self.alpha,
                           td_hat=self.td_hat)
