"""Fixed-base two-link arm: paper eq. (1)-(3) and Properties 1-3.

``M(q) qdd + C(q, qd) qd + G(q) + T_d = tau``, derived from the Lagrangian by
``spacearm.models.derivation`` (sympy) and compiled by numba.  The methods
here are the Python face of the same compiled functions the simulator runs.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from spacearm.models import _generated as gen
from spacearm.models.compiled import (
    CLOSED_MODEL_WORK,
    MODEL_FIXED,
    PLANT_FIXED,
    WORK_SIZE,
    mass_matrices,
)
from spacearm.models.params import ArmParams, to_vector
from spacearm.models.plant import NO_TOPOLOGY
from spacearm.validation import SpacearmError


def as_vector(name: str, value, n: int) -> np.ndarray:
    """A finite float vector of length n, or a SpacearmError naming it."""
    a = np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise SpacearmError(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise SpacearmError(f"{name}: expected finite values, got {a!r}")
    return a


class FixedBaseArm:
    """Two-link planar arm on a fixed base (the paper's model).

    Parameters
    ----------
    params : ArmParams
        Link parameters; the default is the Lewis-Abdallah-Dawson arm.
    """

    plant_code = PLANT_FIXED
    joint_model_code = MODEL_FIXED
    state_size = 4
    state_names = ("q1", "q2", "qd1", "qd2")
    n_joints = 2
    joint_index = (0, 2)
    topology = NO_TOPOLOGY

    def __init__(self, params: ArmParams | None = None) -> None:
        self.params = params if params is not None else ArmParams()
        if not isinstance(self.params, ArmParams):
            raise SpacearmError(f"params: expected ArmParams, got {type(params).__name__}")

    def __repr__(self) -> str:
        return f"FixedBaseArm({self.params!r})"

    @cached_property
    def vector(self) -> np.ndarray:
        """Parameters packed for the compiled functions."""
        return to_vector(self.params)

    def joint_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of a state (or of an (..., 4) array of states)."""
        return x[..., 0:2], x[..., 2:4]

    def initial_state(self, q0, qd0=(0.0, 0.0)) -> np.ndarray:
        return np.concatenate([as_vector("q0", q0, 2), as_vector("qd0", qd0, 2)])

    def start_state(self, q0, qd0=(0.0, 0.0)) -> np.ndarray:
        return self.initial_state(q0, qd0)

    def plant_work_size(self) -> int:
        return WORK_SIZE

    def model_work_size(self) -> int:
        return CLOSED_MODEL_WORK

    def mass_matrix(self, q) -> np.ndarray:
        q = as_vector("q", q, 2)
        out = np.zeros((2, 2))
        gen.fb_mass(self.vector, q[0], q[1], out)
        return out

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """M(q) for an (N, 2) array of configurations, (N, 2, 2)."""
        return mass_matrices(PLANT_FIXED, self.vector, np.ascontiguousarray(q, dtype=float))

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, qd) in the Christoffel form: M' - 2C is skew-symmetric."""
        q = as_vector("q", q, 2)
        qd = as_vector("qd", qd, 2)
        out = np.zeros((2, 2))
        gen.fb_coriolis(self.vector, q[0], q[1], qd[0], qd[1], out)
        return out

    def gravity(self, q) -> np.ndarray:
        q = as_vector("q", q, 2)
        out = np.zeros(2)
        gen.fb_gravity(self.vector, q[0], q[1], out)
        return out

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd = M^-1 (tau - C qd - G)  (eq. 18)."""
        tau = as_vector("tau", tau, 2)
        h = self.coriolis_matrix(q, qd) @ np.asarray(qd, float) + self.gravity(q)
        return np.linalg.solve(self.mass_matrix(q), tau - h)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau = M qdd + C qd + G  (eq. 2 with T_d = 0)."""
        qdd = as_vector("qdd", qdd, 2)
        return (self.mass_matrix(q) @ qdd + self.coriolis_matrix(q, qd) @ np.asarray(qd, float)
                + self.gravity(q))

    def energy(self, q, qd) -> float:
        """Kinetic plus potential energy [J] (potential zero at y = 0)."""
        q = as_vector("q", q, 2)
        qd = as_vector("qd", qd, 2)
        out = np.zeros(2)
        gen.fb_energy(self.vector, q[0], q[1], qd[0], qd[1], out)
        return float(out[0] + out[1])

    def end_effector(self, q) -> np.ndarray:
        q = as_vector("q", q, 2)
        out = np.zeros(2)
        gen.fb_end_effector(self.vector, q[0], q[1], out)
        return out

    def jacobian(self, q) -> np.ndarray:
        """d(end effector)/dq, (2, 2)."""
        q = as_vector("q", q, 2)
        out = np.zeros((2, 2))
        gen.fb_jacobian(self.vector, q[0], q[1], out)
        return out
