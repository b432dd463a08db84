"""Free-floating base carrying the two-link arm (no gravity, base unactuated).

Generalized coordinates ``x = (x0, y0, th0, q1, q2)``: the base's centre of
mass, its attitude, then the joints (q1 from the base's x-axis).  The
equations ``M(x) xdd + C(x, xd) xd = (0, 0, 0, tau1, tau2)`` are derived from
the Lagrangian by ``spacearm.models.derivation``; linear and angular momentum
are conserved since nothing acts on the base.

References
----------
Umetani, Y. and Yoshida, K. (1989). Resolved motion rate control of space
manipulators with generalized Jacobian matrix. IEEE Trans. Robot. Autom.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from spacearm.models import _generated as gen
from spacearm.models.compiled import (
    CLOSED_MODEL_WORK,
    MODEL_GIM,
    PLANT_FREE,
    WORK_SIZE,
    gim_terms,
    make_work,
    mass_matrices,
)
from spacearm.models.fixed_base import as_vector
from spacearm.models.params import ArmParams, BaseParams, to_vector
from spacearm.models.plant import NO_TOPOLOGY
from spacearm.validation import SpacearmError


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


class FreeFloatingArm:
    """Planar free-floating space manipulator.

    Parameters
    ----------
    arm_params : ArmParams
        The links (``g`` is ignored: no gravity in orbit).
    base_params : BaseParams
        The spacecraft base.
    """

    plant_code = PLANT_FREE
    joint_model_code = MODEL_GIM
    state_size = 10
    state_names = ("x0", "y0", "th0", "q1", "q2", "xd0", "yd0", "thd0", "qd1", "qd2")
    n_joints = 2
    joint_index = (3, 8)
    topology = NO_TOPOLOGY

    def __init__(self, arm_params: ArmParams | None = None,
                 base_params: BaseParams | None = None) -> None:
        self.arm = arm_params if arm_params is not None else ArmParams(g=0.0)
        self.base = base_params if base_params is not None else BaseParams()
        if not isinstance(self.arm, ArmParams):
            raise SpacearmError(f"arm_params: expected ArmParams, got {type(self.arm).__name__}")
        if not isinstance(self.base, BaseParams):
            raise SpacearmError(
                f"base_params: expected BaseParams, got {type(self.base).__name__}")

    def __repr__(self) -> str:
        return f"FreeFloatingArm({self.arm!r}, {self.base!r})"

    @property
    def params(self) -> ArmParams:
        return self.arm

    @cached_property
    def vector(self) -> np.ndarray:
        return to_vector(self.arm, self.base)

    def joint_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[..., 3:5], x[..., 8:10]

    def initial_state(self, q0, qd0=(0.0, 0.0), base_pose=(0.0, 0.0, 0.0),
                      base_velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Full state; with the default base velocity zero the momentum is
        whatever the joint rates give: use :meth:`zero_momentum_state` for a
        system at rest in its centre-of-mass frame."""
        return np.concatenate([as_vector("base_pose", base_pose, 3), as_vector("q0", q0, 2),
                               as_vector("base_velocity", base_velocity, 3),
                               as_vector("qd0", qd0, 2)])

    def start_state(self, q0, qd0=(0.0, 0.0)) -> np.ndarray:
        return self.zero_momentum_state(q0, qd0)

    def plant_work_size(self) -> int:
        return WORK_SIZE

    def model_work_size(self) -> int:
        return CLOSED_MODEL_WORK

    def zero_momentum_state(self, q0, qd0=(0.0, 0.0), base_pose=(0.0, 0.0, 0.0)) -> np.ndarray:
        """State whose base velocity makes linear and angular momentum zero."""
        x = self.initial_state(q0, qd0, base_pose)
        M = self.mass_matrix(x[:5])
        x[5:8] = -np.linalg.solve(M[:3, :3], M[:3, 3:] @ x[8:10])
        return x

    def _pos(self, x):
        return as_vector("x", x, 5)

    def mass_matrix(self, x) -> np.ndarray:
        x = self._pos(x)
        out = np.zeros((5, 5))
        gen.ff_mass(self.vector, *x, out)
        return out

    def coriolis_matrix(self, x, xd) -> np.ndarray:
        x = self._pos(x)
        xd = as_vector("xd", xd, 5)
        out = np.zeros((5, 5))
        gen.ff_coriolis(self.vector, *x, *xd, out)
        return out

    def forward_dynamics(self, x, xd, tau) -> np.ndarray:
        """xdd (5,) under joint torques ``tau`` (2,); the base is unactuated."""
        tau = as_vector("tau", tau, 2)
        Q = np.concatenate([np.zeros(3), tau]) - self.coriolis_matrix(x, xd) @ np.asarray(xd)
        return np.linalg.solve(self.mass_matrix(x), Q)

    def energy(self, x, xd) -> float:
        xd = as_vector("xd", xd, 5)
        return float(0.5 * xd @ self.mass_matrix(x) @ xd)

    def center_of_mass(self, x) -> np.ndarray:
        x = self._pos(x)
        out = np.zeros(2)
        gen.ff_com(self.vector, *x, out)
        return out

    def momentum(self, x, xd) -> tuple[np.ndarray, float]:
        """Linear momentum (2,) [kg m/s] and angular momentum about the
        system's centre of mass [kg m^2/s]."""
        x = self._pos(x)
        xd = as_vector("xd", xd, 5)
        p = self.mass_matrix(x) @ xd
        linear = p[0:2]
        # p[2] = dT/dthd0: angular momentum about the base centre of mass
        r = self.center_of_mass(x) - x[0:2]
        return linear, float(p[2] - _cross(r, linear))

    def generalized_inertia(self, q) -> np.ndarray:
        """H*(q) = Hmm - Hbm^T Hbb^-1 Hbm: joint-space inertia at zero momentum."""
        q = as_vector("q", q, 2)
        M = np.zeros((2, 2))
        C = np.zeros((2, 2))
        gim_terms(self.vector, q[0], q[1], 0.0, 0.0, make_work(), M, C)
        return M

    def generalized_coriolis(self, q, qd) -> np.ndarray:
        """C*(q, qd): Christoffel matrix of H*, so H* qdd + C* qd = tau at
        zero momentum."""
        q = as_vector("q", q, 2)
        qd = as_vector("qd", qd, 2)
        M = np.zeros((2, 2))
        C = np.zeros((2, 2))
        gim_terms(self.vector, q[0], q[1], qd[0], qd[1], make_work(), M, C)
        return C

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """H*(q) along an (N, 2) path."""
        return mass_matrices(PLANT_FREE, self.vector, np.ascontiguousarray(q, dtype=float))

    def end_effector(self, x) -> np.ndarray:
        x = self._pos(x)
        out = np.zeros(2)
        gen.ff_end_effector(self.vector, *x, out)
        return out

    def jacobian(self, x) -> np.ndarray:
        """d(end effector)/dx, (2, 5): base columns first."""
        x = self._pos(x)
        out = np.zeros((2, 5))
        gen.ff_jacobian(self.vector, *x, out)
        return out

    def generalized_jacobian(self, x) -> np.ndarray:
        """J*(x) (2, 2): end-effector velocity per joint rate at zero momentum,
        J* = Jm - Jb Hbb^-1 Hbm (the base recoil included)."""
        J = self.jacobian(x)
        M = self.mass_matrix(x)
        return J[:, 3:] - J[:, :3] @ np.linalg.solve(M[:3, :3], M[:3, 3:])

    def link2_point(self, x, point) -> tuple[np.ndarray, np.ndarray]:
        """Position (2,) and Jacobian (2, 5) of a point fixed in link 2 at
        ``point`` (link-2 frame, from joint 2)."""
        x = self._pos(x)
        px, py = as_vector("point", point, 2)
        pos = np.zeros(2)
        jac = np.zeros((2, 5))
        gen.ff_link2_point(self.vector, *x, px, py, pos)
        gen.ff_link2_point_jacobian(self.vector, *x, px, py, jac)
        return pos, jac
