"""Additive joint disturbance T_d of paper eq. (2): M qdd + h + T_d = tau.

``T_d,i(t) = amplitude_i sin(omega_i t + phase_i) + bias_i``.  The paper gives
amplitudes [0.002, 0.2] N m and a sine but no frequency; the default 1 rad/s is
the default of Simulink's Sine Wave block, which the paper's model used.
Per-joint fields take one number for every joint or one number per joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm._fastmath import sin as fast_sin
from spacearm._jit import jit, unique_cache_name
from spacearm.layout import Layout
from spacearm.validation import check_joints, per_joint

DISTURBANCE = Layout("disturbance", joint=("amplitude", "omega", "phase", "bias"))
DIST_HEAD, D_AMP, D_OMEGA, D_PHASE, D_BIAS = DISTURBANCE.constants()
J1, J2 = 0, 1   # the joints of the two-link arm (disturbed2)


@jit(inline="always")
def disturbed(tau, dist, t, out, at):
    """out[at + i] = tau_i - T_d,i(t)  (eq. 2), n joints (compiled code)."""
    n = tau.shape[0]
    for i in range(n):
        u = tau[i] - dist[DIST_HEAD + D_BIAS * n + i]
        amp = dist[DIST_HEAD + D_AMP * n + i]
        if amp != 0.0:
            u -= amp * math.sin(dist[DIST_HEAD + D_OMEGA * n + i] * t
                                + dist[DIST_HEAD + D_PHASE * n + i])
        out[at + i] = u


def _disturbed2(sin, name):
    def disturbed2(tau, dist, t):
        """The two joint torques net of the disturbance, tau - T_d(t) (eq. 2), as
        scalars (the two-link closed form's RK4)."""
        t1 = tau[J1] - dist[DIST_HEAD + D_BIAS * 2 + J1]
        t2 = tau[J2] - dist[DIST_HEAD + D_BIAS * 2 + J2]
        if dist[DIST_HEAD + D_AMP * 2 + J1] != 0.0:
            t1 -= dist[DIST_HEAD + D_AMP * 2 + J1] * sin(
                dist[DIST_HEAD + D_OMEGA * 2 + J1] * t + dist[DIST_HEAD + D_PHASE * 2 + J1])
        if dist[DIST_HEAD + D_AMP * 2 + J2] != 0.0:
            t2 -= dist[DIST_HEAD + D_AMP * 2 + J2] * sin(
                dist[DIST_HEAD + D_OMEGA * 2 + J2] * t + dist[DIST_HEAD + D_PHASE * 2 + J2])
        return t1, t2
    return jit(unique_cache_name(disturbed2, name), nrt=False)


# glibc's sin (the glibc closed-form backend), and spacearm._fastmath's (within
# its MAX_ULP_SINCOS_ANY ulps, no libm call: the default closed-form backend)
disturbed2 = _disturbed2(math.sin, "glibc")
disturbed2_fast = _disturbed2(fast_sin, "fast")


@dataclass(frozen=True)
class SineDisturbance:
    amplitude: float | tuple[float, ...] = (0.002, 0.2)  # [N m]
    omega: float | tuple[float, ...] = (1.0, 1.0)        # [rad/s]
    phase: float | tuple[float, ...] = (0.0, 0.0)        # [rad]
    bias: float | tuple[float, ...] = (0.0, 0.0)         # [N m]

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "bias"):
            object.__setattr__(self, name, check_joints(name, getattr(self, name)))

    @classmethod
    def none(cls) -> SineDisturbance:
        return cls(amplitude=0.0, omega=0.0, phase=0.0, bias=0.0)

    def vector(self, n: int = 2) -> np.ndarray:
        """Packed for the kernel (layout :data:`DISTURBANCE`)."""
        return DISTURBANCE.pack(n, amplitude=self.amplitude, omega=self.omega,
                                phase=self.phase, bias=self.bias)

    def evaluate(self, t, n: int | None = None) -> np.ndarray:
        """T_d at times t: (N, n)."""
        if n is None:
            n = max(np.size(getattr(self, f)) for f in ("amplitude", "omega", "phase", "bias"))
        t = np.atleast_1d(np.asarray(t, float))[:, None]
        a, w, p, b = (per_joint(f, getattr(self, f), n)
                      for f in ("amplitude", "omega", "phase", "bias"))
        return a * np.sin(w * t + p) + b
