"""Additive joint disturbance T_d of paper eq. (2): M qdd + h + T_d = tau.

``T_d,i(t) = amplitude_i sin(omega_i t + phase_i) + bias_i``.  The paper gives
amplitudes [0.002, 0.2] N m and a sine but no frequency; the default 1 rad/s is
the default of Simulink's Sine Wave block, which the paper's model used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm.validation import check_pair


@dataclass(frozen=True)
class SineDisturbance:
    amplitude: tuple[float, float] = (0.002, 0.2)  # [N m]
    omega: tuple[float, float] = (1.0, 1.0)        # [rad/s]
    phase: tuple[float, float] = (0.0, 0.0)        # [rad]
    bias: tuple[float, float] = (0.0, 0.0)         # [N m]

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "bias"):
            object.__setattr__(self, name, check_pair(name, getattr(self, name)))

    @classmethod
    def none(cls) -> SineDisturbance:
        return cls(amplitude=(0.0, 0.0))

    def vector(self) -> np.ndarray:
        """Packed for the kernel (layout ``kernel.DIST_SIZE``)."""
        return np.array([*self.amplitude, *self.omega, *self.phase, *self.bias])

    def evaluate(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))[:, None]
        return (np.asarray(self.amplitude) * np.sin(np.asarray(self.omega) * t
                                                    + np.asarray(self.phase))
                + np.asarray(self.bias))
