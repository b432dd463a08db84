"""A joint-space PID, written as a user would add a controller: this one file
and one ``register`` call, no other file of the package edited.

tau = -Kp e - Ki z - Kd e',  z the integral of e (the controller's state,
advanced once per control sample: z <- z + Ts e).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm._jit import jit
from spacearm.controllers import Controller, logged, register
from spacearm.controllers.base import gains
from spacearm.layout import Layout

PARAMS = Layout("pid", head=(("ts", 1),), joint=("kp", "ki", "kd"))
P_HEAD, P_TS, P_KP, P_KI, P_KD = PARAMS.constants()
STATE = Layout("pid state", joint=("z",))
S_HEAD, S_Z = STATE.constants()
LOG = logged("pid", s=("rad", "the error e"), z=("rad s", "the integral of the error"))
L_HEAD, L_S, L_Z = LOG.constants()


@jit(inline="always")
def pid_step(c, model, t, y, r, tau):
    n = tau.shape[0]
    cp, cs, log = c.params, c.state, c.log
    for i in range(n):
        e = y[i] - r[i]
        ed = y[n + i] - r[n + i]
        z = cs[S_HEAD + S_Z * n + i]
        tau[i] = (-cp[P_HEAD + P_KP * n + i] * e - cp[P_HEAD + P_KI * n + i] * z
                  - cp[P_HEAD + P_KD * n + i] * ed)
        cs[S_HEAD + S_Z * n + i] = z + cp[P_TS] * e
        log[L_HEAD + L_S * n + i] = e
        log[L_HEAD + L_Z * n + i] = z


@dataclass(frozen=True)
class PID(Controller):
    kp: float | tuple[float, ...] = 100.0
    ki: float | tuple[float, ...] = 50.0
    kd: float | tuple[float, ...] = 20.0

    step = pid_step
    LOG = LOG
    JOINT_FIELDS = ("kp", "ki", "kd")

    def __post_init__(self) -> None:
        for name in self.JOINT_FIELDS:
            object.__setattr__(self, name, gains(name, getattr(self, name)))
        super().__post_init__()

    def params_vector(self) -> np.ndarray:
        return PARAMS.pack(self.n_joints, ts=self.sample_time, kp=self.kp, ki=self.ki,
                           kd=self.kd)

    def initial_state(self) -> np.ndarray:
        return STATE.pack(self.n_joints)


register("pid", PID)
