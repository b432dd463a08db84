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
from spacearm.controllers.base import (
    CTRL_SMC,
    Controller,
    gains,
    switch,
    switching_code,
)
from spacearm.models.compiled import CTRL_WORK, joint_model_terms
from spacearm.validation import check_pair, check_positive


@dataclass(frozen=True)
class SMC(Controller):
    """Sliding mode control.

    Parameters
    ----------
    lam : (float, float)
        Sliding-surface slope Lambda [1/s].
    A : (float, float)
        Linear reaching gain [N m s/rad] (paper: A = [12.5, 15]).
    alpha : (float, float)
        Switching gain [N m] (paper: alpha = [0.05, 0.05]).
    switching : str
        ``sign``, ``sat``, ``tanh`` or ``sin`` (paper).
    phi : float
        Boundary-layer width of ``sat`` and ``tanh`` [rad/s].
    td_hat : (float, float)
        Disturbance estimate fed forward [N m].
    """

    lam: tuple[float, float] = (5.0, 5.0)
    A: tuple[float, float] = (12.5, 15.0)
    alpha: tuple[float, float] = (0.05, 0.05)
    switching: str = "sin"
    phi: float = 0.05
    td_hat: tuple[float, float] = (0.0, 0.0)

    code = CTRL_SMC

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "lam", gains("lam", self.lam, positive=True))
        object.__setattr__(self, "A", gains("A", self.A))
        object.__setattr__(self, "alpha", gains("alpha", self.alpha))
        switching_code(self.switching)
        object.__setattr__(self, "phi", check_positive("phi", self.phi))
        object.__setattr__(self, "td_hat", check_pair("td_hat", self.td_hat))

    def params_vector(self) -> np.ndarray:
        return np.array([*self.lam, *self.A, *self.alpha,
                         switching_code(self.switching), self.phi, *self.td_hat])


@jit(inline="always")
def smc_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log):
    joint_model_terms(model, mp, y[0], y[1], y[2], y[3], work, M, C, G)
    kind = int(cp[6])
    phi = cp[7]
    vr = work[CTRL_WORK:CTRL_WORK + 2]
    ar = work[CTRL_WORK + 2:CTRL_WORK + 4]
    sw = work[CTRL_WORK + 4:CTRL_WORK + 6]
    for i in range(2):
        lam = cp[i]
        e = y[i] - r[i]                       # eq. (4)
        ed = y[2 + i] - r[2 + i]              # eq. (5)
        s = lam * e + ed                      # eq. (7)
        vr[i] = r[2 + i] - lam * e            # eq. (8)
        ar[i] = r[4 + i] - lam * ed           # eq. (9)
        sw[i] = -cp[4 + i] * switch(kind, s, phi) - cp[2 + i] * s
        log[i] = s
        log[6 + i] = lam
        log[8 + i] = 1.0
        log[14 + i] = sw[i]
    for i in range(2):
        tau[i] = (M[i, 0] * ar[0] + M[i, 1] * ar[1] + C[i, 0] * vr[0]
                  + C[i, 1] * vr[1] + G[i] + cp[8 + i] + sw[i])  # eq. (17)
