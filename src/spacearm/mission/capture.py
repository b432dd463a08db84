"""The capture: the debris becomes part of link 2, momentum conserved.

At ``t_c`` the gripper closes and the debris is rigidly joined to the end
effector where it is: its centre of mass, seen from the end effector in the
link-2 frame, becomes the payload ``offset`` and the combined plant is
``FreeFloatingArm(arm.with_payload(Payload(m_d, I_d, offset)), base)``.

The joining is a perfectly inelastic impact, short enough that the
configuration ``x`` does not change while the velocities jump.  The contact
impulses are internal to chaser + debris, so the generalized momentum of the
union is conserved:

    M_c(x) xd+ = M_a(x) xd- + J_d(x)^T p_d

with ``M_a`` the chaser's mass matrix, ``M_c`` the combined plant's
(``M_c = M_a + J_d^T diag(m_d, m_d, I_d) J_d``), ``J_d`` the (3, 5) Jacobian
of the debris seen as a body fixed in link 2 (rows: the velocity of its
centre of mass, from ``FreeFloatingArm.link2_point``, and its rotation rate,
``[0, 0, 1, 1, 1]``), and ``p_d = (m_d v_d, I_d w_d)`` its momentum just
before.  The first three rows are the linear momentum and the angular
momentum about the base centre of mass, so both are conserved (the base is
free), and the kinetic energy lost is the work of the contact impulse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm.mission.debris import Debris
from spacearm.models import FreeFloatingArm, Payload
from spacearm.validation import SpacearmError


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass
class Impact:
    """The outcome of a capture.

    Attributes
    ----------
    plant : FreeFloatingArm
        Chaser + debris (link 2 carries the debris).
    payload : Payload
        The debris as grasped (offset in the link-2 frame from the end effector).
    x_minus, x_plus : (10,) states just before and just after
    position_error, velocity_error : float
        Distance [m] and relative speed [m/s] of end effector and grasp point.
    momentum_before, momentum_after : dict
        Linear (2,) and angular momentum about the inertial origin of
        chaser + debris.
    energy_before, energy_after : float
        Kinetic energy [J] (the difference is dissipated in the grasp).
    """

    plant: FreeFloatingArm
    payload: Payload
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
        a = self.momentum_before["angular"]
        b = self.momentum_after["angular"]
        return float(abs(b - a) / max(abs(a), 1e-300))

    def summary(self) -> dict:
        return {
            "position_error_m": self.position_error,
            "velocity_error_m_s": self.velocity_error,
            "payload_offset_m": list(self.payload.offset),
            "linear_momentum_before": list(map(float, self.momentum_before["linear"])),
            "linear_momentum_after": list(map(float, self.momentum_after["linear"])),
            "angular_momentum_before": float(self.momentum_before["angular"]),
            "angular_momentum_after": float(self.momentum_after["angular"]),
            "linear_momentum_rel_error": self.linear_momentum_error,
            "angular_momentum_rel_error": self.angular_momentum_error,
            "kinetic_energy_before_J": self.energy_before,
            "kinetic_energy_after_J": self.energy_after,
            "joint_rates_before_deg_s": np.degrees(self.x_minus[8:10]).tolist(),
            "joint_rates_after_deg_s": np.degrees(self.x_plus[8:10]).tolist(),
        }


def system_momentum(plant: FreeFloatingArm, x, xd) -> tuple[np.ndarray, float]:
    """Linear momentum and angular momentum about the inertial origin."""
    forms = plant.closed_form
    lin, ang_com = forms.momentum(x, xd)
    com = forms.center_of_mass(x)
    return lin, ang_com + _cross(com, lin)


def debris_jacobian(plant: FreeFloatingArm, x, point) -> tuple[np.ndarray, np.ndarray]:
    """Position (2,) and (3, 5) Jacobian (velocity; rotation rate) of a body
    whose centre of mass is at ``point`` in the link-2 frame (from joint 2)."""
    pos, jv = plant.closed_form.link2_point(x, point)
    J = np.vstack([jv, [0.0, 0.0, 1.0, 1.0, 1.0]])
    return pos, J


def grasp(plant: FreeFloatingArm, state: np.ndarray, debris: Debris, t: float) -> Impact:
    """Join ``debris`` to the end effector of ``plant`` at time ``t``.

    Parameters
    ----------
    plant : FreeFloatingArm
        The chaser as it flies (the true arm).
    state : (10,) the chaser's state just before the impact
    debris : Debris
    t : float
        The impact time [s].
    """
    state = np.asarray(state, dtype=float)
    if state.shape != (10,) or not np.all(np.isfinite(state)):
        raise SpacearmError("state: expected 10 finite numbers (free-floating state)")
    x, xd = state[:5], state[5:]
    arm, base = plant.two_link.arm, plant.two_link.base
    forms = plant.closed_form
    a2 = x[2] + x[3] + x[4]                      # absolute angle of link 2
    ee = forms.end_effector(x)
    c = debris.centre_at(t)
    d = c - ee
    ca, sa = math.cos(a2), math.sin(a2)
    offset = (ca * d[0] + sa * d[1], -sa * d[0] + ca * d[1])   # R(a2)^T d
    payload = Payload(m=debris.mass, I=debris.inertia, offset=offset)
    combined = FreeFloatingArm(arm.with_payload(payload), base)
    point = (arm.l[1] + offset[0], offset[1])
    pos, J = debris_jacobian(plant, x, point)
    if not np.allclose(pos, c, atol=1e-9, rtol=0):
        raise AssertionError("payload placement: the debris centre moved in the grasp")
    p_lin, h = debris.momentum()
    p_d = np.array([p_lin[0], p_lin[1], h])
    Ma = forms.mass_matrix(x)
    Mc = combined.closed_form.mass_matrix(x)
    rhs = Ma @ xd + J.T @ p_d
    xd_plus = np.linalg.solve(Mc, rhs)
    # a few steps of iterative refinement: the test asks 1e-10 on momentum
    for _ in range(2):
        xd_plus += np.linalg.solve(Mc, rhs - Mc @ xd_plus)

    # grasp errors (the gripper closes wherever the end effector is)
    Jee = forms.jacobian(x)
    v_ee = Jee @ xd
    g, vg, _ = debris.grasp_point(t)
    lin_a, ang_a = system_momentum(plant, x, xd)
    before = {"linear": lin_a + p_lin,
              "angular": ang_a + debris.angular_momentum_about(t)}
    lin_c, ang_c = system_momentum(combined, x, xd_plus)
    after = {"linear": lin_c, "angular": ang_c}
    v_d = np.asarray(debris.velocity)
    e_before = (forms.energy(x, xd) + 0.5 * debris.mass * float(v_d @ v_d)
                + 0.5 * debris.inertia * debris.spin**2)
    e_after = combined.closed_form.energy(x, xd_plus)
    return Impact(plant=combined, payload=payload, x_minus=state.copy(),
                  x_plus=np.concatenate([x, xd_plus]),
                  position_error=float(np.linalg.norm(ee - g)),
                  velocity_error=float(np.linalg.norm(v_ee - vg)),
                  momentum_before=before, momentum_after=after,
                  energy_before=float(e_before), energy_after=float(e_after))
