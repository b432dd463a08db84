"""Additive joint disturbance T_d of paper eq. (2): M qdd + h + T_d = tau.

``T_d,i(t) = amplitude_i sin(omega_i t + phase_i) + bias_i``.  The paper gives
amplitudes [0.002, 0.2] N m and a sine but no frequency; the default 1 rad/s is
the default of Simulink's Sine Wave block, which the paper's model used.
Per-joint fields take one number for every joint or one number per joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm.layout import Layout
from spacearm.validation import check_joints, per_joint

DISTURBANCE = Layout("disturbance", joint=("amplitude", "omega", "phase", "bias"))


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
