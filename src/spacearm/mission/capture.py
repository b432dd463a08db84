"""The capture: the debris becomes part of the gripper's link, momentum conserved.

At ``t_c`` the gripper closes and the debris is rigidly joined to the
gripper's link where it is: its centre of mass and inertia, seen in the
gripper's frame, become a payload of that link, and the combined plant is
``plant.with_payload(gripper, m_d, com, I_d)`` (for the paper's two-link
arm, ``ArmParams.with_payload``: it keeps its closed form).

The joining is a perfectly inelastic impact, short enough that the
configuration ``q`` does not change while the velocities jump.  The contact
impulses are internal to chaser + debris, so the generalized momentum of the
union is conserved:

    M_c(q) v+ = M_a(q) v- + J_d(q)^T p_d

with ``M_a`` the chaser's mass matrix, ``M_c`` the combined plant's
(``M_c = M_a + J_d^T diag(m_d, m_d, m_d, I_d) J_d``), ``J_d`` the (6, nv)
Jacobian of the debris seen as a body fixed in the gripper's link (the
velocity of its centre of mass and its angular velocity, world axes:
``Robot.jacobian``), and ``p_d = (m_d v_d, I_d w_d)`` its momentum just
before.  The base is free, so the rows of the base are the linear momentum
and the angular momentum: both are conserved, and the kinetic energy lost is
the work of the contact impulse.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm.mission.debris import Debris
from spacearm.mission.planning import task_dims
from spacearm.validation import SpacearmError


@dataclass(frozen=True)
class Grasped:
    """The debris as grasped: its mass [kg], its centre of mass ``offset`` (3,)
    [m] and its inertia (3x3) [kg m^2] in the gripper's frame."""

    m: float
    offset: np.ndarray
    inertia: np.ndarray


@dataclass
class Impact:
    """The outcome of a capture.

    Attributes
    ----------
    plant : Robot
        Chaser + debris (the gripper's link carries the debris).
    payload : Grasped
        The debris as grasped.
    x_minus, x_plus : states just before and just after
    position_error, velocity_error : float
        Distance [m] and relative speed [m/s] of the gripper and the grasp point.
    momentum_before, momentum_after : dict
        Linear and angular momentum about the inertial origin of chaser +
        debris (the x-y components and the z moment for a chaser in the plane).
    energy_before, energy_after : float
        Kinetic energy [J] (the difference is dissipated in the grasp).
    """

    plant: object
    payload: Grasped
    x_minus: np.ndarray
    x_plus: np.ndarray
    position_error: float
    velocity_error: float
    momentum_before: dict
    momentum_after: dict
    energy_before: float
    energy_after: float

    @property
    def linear_momentum_error(self) -> float:
        """|p+ - p-| / max(|p-|, tiny) (relative)."""
        a = np.asarray(self.momentum_before["linear"])
        b = np.asarray(self.momentum_after["linear"])
        return float(np.linalg.norm(b - a) / max(np.linalg.norm(a), 1e-300))

    @property
    def angular_momentum_error(self) -> float:
        a = np.asarray(self.momentum_before["angular"])
        b = np.asarray(self.momentum_after["angular"])
        return float(np.linalg.norm(b - a) / max(np.linalg.norm(a), 1e-300))

    def summary(self) -> dict:
        nq = self.plant.nq
        n = self.plant.n_joints
        d = task_dims(self.plant)

        def listed(v):
            return float(v) if np.ndim(v) == 0 else list(map(float, v))

        return {
            "position_error_m": self.position_error,
            "velocity_error_m_s": self.velocity_error,
            "payload_offset_m": list(map(float, self.payload.offset[:d])),
            "linear_momentum_before": listed(self.momentum_before["linear"]),
            "linear_momentum_after": listed(self.momentum_after["linear"]),
            "angular_momentum_before": listed(self.momentum_before["angular"]),
            "angular_momentum_after": listed(self.momentum_after["angular"]),
            "linear_momentum_rel_error": self.linear_momentum_error,
            "angular_momentum_rel_error": self.angular_momentum_error,
            "kinetic_energy_before_J": self.energy_before,
            "kinetic_energy_after_J": self.energy_after,
            "joint_rates_before_deg_s": np.degrees(self.x_minus[-n:]).tolist(),
            "joint_rates_after_deg_s": np.degrees(self.x_plus[nq:][-n:]).tolist(),
        }


def system_momentum(plant, q, v) -> tuple[np.ndarray, np.ndarray | float]:
    """Linear momentum and angular momentum about the inertial origin: the x-y
    components and the z moment for a chaser in the plane, 3-D otherwise."""
    P, L = plant.momentum(q, v)
    if task_dims(plant) == 2:
        return P[:2], float(L[2])
    return P, L


def _view(plant, P: np.ndarray, L: np.ndarray):
    return (P[:2], float(L[2])) if task_dims(plant) == 2 else (P, L)


def grasp(plant, state: np.ndarray, debris: Debris, t: float,
          gripper: str = "end_effector") -> Impact:
    """Join ``debris`` to the gripper of ``plant`` at time ``t``.

    Parameters
    ----------
    plant : Robot
        The chaser as it flies (the true one), on a planar or free base.
    state : the chaser's state just before the impact
    debris : Debris
    t : float
        The impact time [s].
    gripper : str
        The link that grasps.
    """
    state = np.asarray(state, dtype=float)
    nq = plant.nq
    if state.shape != (plant.state_size,) or not np.all(np.isfinite(state)):
        raise SpacearmError(f"state: expected {plant.state_size} finite numbers (the "
                            "chaser's state)")
    q, v = state[:nq], state[nq:]
    d = task_dims(plant)
    T = plant.frame_pose(q, gripper)
    R, p = T[:3, :3], T[:3, 3]
    c = debris.centre_3d(t)
    offset = R.T @ (c - p)
    inertia = R.T @ debris.inertia_tensor() @ R
    combined = plant.with_payload(gripper, debris.mass, offset, inertia)
    J = plant.jacobian(q, gripper, offset)
    if not np.allclose((T @ np.append(offset, 1.0))[:3], c, atol=1e-9, rtol=0):
        raise AssertionError("payload placement: the debris centre moved in the grasp")
    v_d = np.append(np.asarray(debris.velocity, float), 0.0)
    w_d = np.array([0.0, 0.0, debris.spin])
    I_w = debris.inertia_tensor()
    p_d = np.concatenate([debris.mass * v_d, I_w @ w_d])
    Ma = plant.mass_matrix(q)
    Mc = combined.mass_matrix(q)
    rhs = Ma @ v + J.T @ p_d
    v_plus = np.linalg.solve(Mc, rhs)
    # a few steps of iterative refinement: the test asks 1e-10 on momentum
    for _ in range(2):
        v_plus += np.linalg.solve(Mc, rhs - Mc @ v_plus)

    # grasp errors (the gripper closes wherever it is)
    v_ee = plant.jacobian(q, gripper)[:d] @ v
    g, vg, _ = (a[:d] for a in debris.grasp_point_3d(t))
    P_a, L_a = plant.momentum(q, v)
    before = _view(plant, P_a + debris.mass * v_d,
                   L_a + I_w @ w_d + np.cross(c, debris.mass * v_d))
    after = _view(plant, *combined.momentum(q, v_plus))
    e_before = (plant.energy(q, v)[0] + 0.5 * debris.mass * float(v_d @ v_d)
                + 0.5 * float(w_d @ I_w @ w_d))
    e_after = combined.energy(q, v_plus)[0]
    return Impact(plant=combined, payload=Grasped(debris.mass, offset, inertia),
                  x_minus=state.copy(), x_plus=np.concatenate([q, v_plus]),
                  position_error=float(np.linalg.norm(p[:d] - g)),
                  velocity_error=float(np.linalg.norm(v_ee - vg)),
                  momentum_before={"linear": before[0], "angular": before[1]},
                  momentum_after={"linear": after[0], "angular": after[1]},
                  energy_before=float(e_before), energy_after=float(e_after))
