"""Approach planning: an end-effector path that meets the grasp point, turned
into joint references with the generalized Jacobian.

1. **Cartesian path.**  A quintic Hermite polynomial per axis from the end
   effector at rest at ``t = 0`` to the grasp point at ``t_c`` with the grasp
   point's position, velocity *and* acceleration there, so that the end
   effector arrives moving with the rim (zero relative velocity) and keeps
   following it to second order.

2. **Joint references.**  With the chaser's momentum zero (it starts at rest
   and nothing external acts on it), the base velocity is fixed by the joint
   rates, ``xd_b = -Hbb^-1 Hbm qd``, and the end-effector velocity is
   ``v = J*(x) qd`` with the generalized Jacobian
   ``J* = Jm - Jb Hbb^-1 Hbm`` (Umetani & Yoshida 1989): the base's recoil is
   part of the map.  The reference is the solution of

       qd = J*(x)^-1 (v_d(t) + K (p_d(t) - p(x))),   xd_b = -Hbb^-1 Hbm qd,

   integrated with RK4 on the controller's sample grid (closed-loop inverse
   kinematics: the ``K`` term removes the drift of the integration).  The
   base pose is integrated alongside, since ``p(x)`` depends on it.  ``qdd``
   is the derivative of ``qd`` on the grid (second-order differences).

3. **Checks, before anything is simulated** (each a :class:`SpacearmError`
   naming what failed): the grasp point within reach of the shoulder, the
   path away from singular configurations of ``J*``, the inverse kinematics
   converged, the references inside the joint safe region, the torque the
   nominal model needs within the actuator limits, and the path outside the
   debris disc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from spacearm.mission.debris import Debris
from spacearm.models import FreeFloatingArm
from spacearm.models import _generated as gen
from spacearm.models.backends.closed_form import SCRATCH_END, gim_terms
from spacearm.simulation import JointLimits
from spacearm.trajectories import Tabulated
from spacearm.validation import SpacearmError


class PlanningError(SpacearmError):
    """The approach cannot be planned (unreachable, singular, unsafe...).

    ``cause`` says which check failed, so that a caller can name the inputs
    to change: ``"t_capture"``, ``"reach"``, ``"singular"``, ``"ik"``,
    ``"limits"``, ``"torque"``, ``"clearance"``.
    """

    def __init__(self, message: str, cause: str = "") -> None:
        super().__init__(message)
        self.cause = cause


def hermite_quintic(p0, v0, a0, p1, v1, a1, T: float) -> np.ndarray:
    """Coefficients (6, d) of ``p(t) = sum_k c_k t^k`` on [0, T] with the
    given position, velocity and acceleration at both ends."""
    p0, v0, a0, p1, v1, a1 = (np.atleast_1d(np.asarray(v, float)) for v in
                              (p0, v0, a0, p1, v1, a1))
    A = np.array([
        [1, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 0],
        [0, 0, 2, 0, 0, 0],
        [1, T, T**2, T**3, T**4, T**5],
        [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
        [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3],
    ], dtype=float)
    return np.linalg.solve(A, np.vstack([p0, v0, a0, p1, v1, a1]))


def eval_poly(c: np.ndarray, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration (N, d) of :func:`hermite_quintic`."""
    t = np.atleast_1d(np.asarray(t, float))[:, None]
    k = np.arange(6)
    P = t ** k
    pos = P @ c
    dP = np.where(k >= 1, k * t ** np.maximum(k - 1, 0), 0.0)
    ddP = np.where(k >= 2, k * (k - 1) * t ** np.maximum(k - 2, 0), 0.0)
    return pos, dP @ c, ddP @ c


class _ZeroMomentum:
    """Zero-momentum kinematics of a free-floating arm (allocation-light)."""

    def __init__(self, model: FreeFloatingArm) -> None:
        self.p = model.two_link.vector
        self.M = np.zeros((5, 5))
        self.J = np.zeros((2, 5))
        self.ee = np.zeros(2)

    def eval(self, z):
        """(end effector (2,), J* (2, 2), X = Hbb^-1 Hbm (3, 2)) at z (5,)."""
        a = (float(z[0]), float(z[1]), float(z[2]), float(z[3]), float(z[4]))
        gen.ff_mass(self.p, *a, self.M)
        gen.ff_jacobian(self.p, *a, self.J)
        gen.ff_end_effector(self.p, *a, self.ee)
        X = np.linalg.solve(self.M[:3, :3], self.M[:3, 3:])
        Js = self.J[:, 3:] - self.J[:, :3] @ X
        return self.ee.copy(), Js, X


def _zero_momentum_state(model, q0, base_pose) -> np.ndarray:
    """The chaser at rest (joints at q0, the base at ``base_pose``), zero momentum."""
    x = np.concatenate([np.asarray(base_pose, float), np.asarray(q0, float), np.zeros(5)])
    M = model.closed_form.mass_matrix(x[:5])
    x[5:8] = -np.linalg.solve(M[:3, :3], M[:3, 3:] @ x[8:10])
    return x


def _sigma_min(A: np.ndarray) -> float:
    # smallest singular value of a 2x2 matrix
    a, b, c, d = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
    s1 = a * a + b * b + c * c + d * d
    det = abs(a * d - b * c)
    disc = math.sqrt(max(s1 * s1 - 4 * det * det, 0.0))
    return math.sqrt(max(0.5 * (s1 - disc), 0.0))


@dataclass
class ApproachPlan:
    """The planned approach, on the controller's sample grid.

    Attributes
    ----------
    t : (N,) [s], from 0 to t_c
    q, qd, qdd : (N, 2) joint references [rad], [rad/s], [rad/s^2]
    base : (N, 3) base pose (x0, y0, th0) the reference implies (zero momentum)
    ee_path, ee_velocity : (N, 2) the Cartesian path the end effector follows
    t_plan : (M,) the planner's own (coarser) integration grid [s]
    ee : (M, 2) the end effector of the integrated configuration on it
    tau : (M, 2) the torque the nominal model needs along it [N m]
    x0 : (10,) the chaser's initial state
    grasp_position, grasp_velocity : (2,) the grasp point at t_c
    position_error, velocity_error : float
        Kinematic miss of the reference at t_c [m], [m/s].
    sigma_min : float
        Smallest singular value of J* along the path [m/rad].
    clearance : float
        Smallest distance of the path to the debris rim before the last
        ``clearance_window`` seconds [m] (negative: through the debris).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    base: np.ndarray
    ee_path: np.ndarray
    ee_velocity: np.ndarray
    ee: np.ndarray
    t_plan: np.ndarray
    tau: np.ndarray
    x0: np.ndarray
    grasp_position: np.ndarray
    grasp_velocity: np.ndarray
    position_error: float
    velocity_error: float
    sigma_min: float
    clearance: float
    path_length: float

    @property
    def reference(self) -> Tabulated:
        return Tabulated(self.t, self.q, self.qd, self.qdd)

    def summary(self) -> dict:
        return {
            "t_capture_s": float(self.t[-1]),
            "path_length_m": self.path_length,
            "reference_position_error_m": self.position_error,
            "reference_velocity_error_m_s": self.velocity_error,
            "sigma_min_m_rad": self.sigma_min,
            "debris_clearance_m": self.clearance,
            "q_capture_deg": np.degrees(self.q[-1]).tolist(),
            "qd_capture_deg_s": np.degrees(self.qd[-1]).tolist(),
            "peak_reference_torque_Nm": np.abs(self.tau).max(axis=0).tolist(),
            "base_attitude_change_deg": float(np.degrees(self.base[-1, 2] - self.base[0, 2])),
        }


def plan_approach(model: FreeFloatingArm, q0, debris: Debris, t_capture: float,
                  step: float, *, limits: JointLimits | None = None,
                  tau_max=(math.inf, math.inf), base_pose=(0.0, 0.0, 0.0),
                  ik_gain: float = 20.0, min_sigma: float = 0.05,
                  reach_margin: float = 0.02, clearance_window: float = 0.5,
                  penetration_tol: float = 0.005, plan_step: float = 0.01) -> ApproachPlan:
    """Plan the approach of ``model``'s end effector to ``debris``' grasp point.

    Parameters
    ----------
    model : FreeFloatingArm
        The chaser as the planner knows it (the controllers' nominal model).
    q0 : (2,) initial joint angles [rad]; the chaser starts at rest.
    debris : Debris
    t_capture : float
        t_c [s]; a whole number of ``step``.
    step : float
        Grid of the reference (the controller's sample time) [s].
    limits : JointLimits, optional
        The joint safe region the reference must stay in.
    tau_max : (2,) actuator limits the nominal torque must respect [N m].
    base_pose : (3,) the base's initial pose.
    ik_gain : float
        K of the closed-loop inverse kinematics [1/s].
    min_sigma : float
        Smallest acceptable singular value of J* [m/rad].
    reach_margin : float
        Share of the arm's reach kept in reserve (0.02: 2 %).
    clearance_window : float
        Final part of the approach where the path may touch the rim [s].
    penetration_tol : float
        How deep the path may cut into the debris disc before that [m].
    plan_step : float
        Largest integration step of the inverse kinematics [s]; the result is
        interpolated (cubic Hermite) onto the ``step`` grid.

    Raises
    ------
    PlanningError
        When the target is out of reach, the path nears a singularity, the
        references leave the safe region or need more torque than available,
        or the path goes through the debris.
    """
    limits = limits if limits is not None else JointLimits()
    n = int(round(t_capture / step))
    if n < 2 or abs(n * step - t_capture) > 1e-9 * max(t_capture, 1.0):
        raise PlanningError(f"t_capture: expected a whole number (>= 2) of control samples "
                            f"of {step:g} s, got {t_capture:g} s", cause="t_capture")
    t = step * np.arange(n + 1)
    arm, base = model.two_link.arm, model.two_link.base
    q0 = np.asarray(q0, float)
    x0 = _zero_momentum_state(model, q0, base_pose)
    g, vg, ag = debris.grasp_point(t_capture)

    # -- reach (from the shoulder at t = 0; the base recoil is checked by J*) --
    th = base_pose[2]
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    shoulder = np.asarray(base_pose[:2]) + R @ np.asarray(base.mount)
    reach = arm.l[0] + arm.l[1]
    inner = abs(arm.l[0] - arm.l[1])
    dist = float(np.linalg.norm(g - shoulder))
    if dist > (1.0 - reach_margin) * reach:
        raise PlanningError(
            f"unreachable target: the grasp point at t_c = {t_capture:g} s, "
            f"({g[0]:.3f}, {g[1]:.3f}) m, is {dist:.3f} m from the shoulder; the arm reaches "
            f"{reach:.3f} m (less a {100 * reach_margin:g} % margin)", cause="reach")
    if dist < inner + reach_margin * reach:
        raise PlanningError(
            f"unreachable target: the grasp point at t_c = {t_capture:g} s is {dist:.3f} m "
            f"from the shoulder, inside the arm's inner limit {inner:.3f} m", cause="reach")

    kin = _ZeroMomentum(model)
    ee0, _, _ = kin.eval(x0[:5])
    coef = hermite_quintic(ee0, (0, 0), (0, 0), g, vg, ag, t_capture)

    # -- closed-loop inverse kinematics, RK4 on the grid --
    sig = [math.inf]

    def f(k_time: float, z: np.ndarray, pd_: np.ndarray, vd_: np.ndarray):
        ee, Js, X = kin.eval(z)
        s = _sigma_min(Js)
        if s < min_sigma:
            q = np.degrees(z[3:5])
            raise PlanningError(
                f"the approach passes near a singular configuration at t = {k_time:.3f} s "
                f"(q = ({q[0]:.1f}, {q[1]:.1f}) deg, smallest singular value of the "
                f"generalized Jacobian {s:.3g} < {min_sigma:g} m/rad): the target is at "
                "the edge of the reachable workspace", cause="singular")
        sig[0] = min(sig[0], s)
        qd = np.linalg.solve(Js, vd_ + ik_gain * (pd_ - ee))
        out = np.empty(5)
        out[0:3] = -X @ qd
        out[3:5] = qd
        return out

    # integrate on a grid of at most ``plan_step`` (the kinematics are smooth),
    # then interpolate q, qd (cubic Hermite) onto the controller's grid
    m = max(1, math.ceil(t_capture / plan_step - 1e-9))
    tc = np.linspace(0.0, t_capture, m + 1)
    h = tc[1] - tc[0]
    half = 0.5 * h
    p_c, v_c, _ = eval_poly(coef, tc)
    p_m, v_m, _ = eval_poly(coef, tc[:-1] + half)
    Z = np.empty((m + 1, 5))
    Zd = np.empty((m + 1, 5))
    Z[0] = x0[:5]
    z = Z[0].copy()
    for k in range(m):
        k1 = f(tc[k], z, p_c[k], v_c[k])
        Zd[k] = k1
        k2 = f(tc[k] + half, z + half * k1, p_m[k], v_m[k])
        k3 = f(tc[k] + half, z + half * k2, p_m[k], v_m[k])
        k4 = f(tc[k + 1], z + h * k3, p_c[k + 1], v_c[k + 1])
        z = z + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        Z[k + 1] = z
    Zd[m] = f(tc[m], z, p_c[m], v_c[m])
    spline = CubicHermiteSpline(tc, Z, Zd, axis=0)
    Zf = spline(t)
    Zf[-1] = Z[-1]
    Zdf = spline(t, 1)
    Zdf[-1] = Zd[-1]
    q, qd = Zf[:, 3:5], Zdf[:, 3:5]
    qdd = np.gradient(qd, step, axis=0, edge_order=2)

    # -- how well the reference meets the grasp point (kinematically) --
    ee_c = np.empty((m + 1, 2))
    for k in range(m + 1):
        ee_c[k] = kin.eval(Z[k])[0]
    ee_end, Js_end, _ = kin.eval(Zf[-1])
    pos_err = float(np.linalg.norm(ee_end - g))
    vel_err = float(np.linalg.norm(Js_end @ qd[-1] - vg))
    ik_err = float(np.max(np.linalg.norm(ee_c - p_c, axis=1)))
    if ik_err > 1e-3:
        raise PlanningError(f"the inverse kinematics could not follow the approach path "
                            f"(error up to {ik_err:.3g} m)", cause="ik")

    # -- joint safe region --
    lo, hi = np.asarray(limits.lower), np.asarray(limits.upper)
    for j in range(2):
        bad = np.nonzero((q[:, j] < lo[j]) | (q[:, j] > hi[j]))[0]
        if bad.size:
            k = bad[0]
            raise PlanningError(
                f"the approach reference leaves the safe region of joint {j + 1} "
                f"[{math.degrees(lo[j]):.4g}, {math.degrees(hi[j]):.4g}] deg at "
                f"t = {t[k]:.3f} s (q{j + 1} = {math.degrees(q[k, j]):.2f} deg)", cause="limits")

    # -- torque the nominal model needs: H* qdd + C* qd --
    qdd_c = spline(tc, 2)[:, 3:5]
    qdd_c[-1] = qdd[-1]
    tau = np.empty((m + 1, 2))
    work = np.zeros(SCRATCH_END)
    H = np.zeros((2, 2))
    Cs = np.zeros((2, 2))
    for k in range(m + 1):
        gim_terms(model.two_link.vector, Z[k, 3], Z[k, 4], Zd[k, 3], Zd[k, 4], work, H, Cs)
        tau[k] = H @ qdd_c[k] + Cs @ Zd[k, 3:5]
    tmax = np.broadcast_to(np.asarray(tau_max, float), (2,))
    for j in range(2):
        bad = np.nonzero(np.abs(tau[:, j]) > tmax[j])[0]
        if bad.size:
            k = bad[0]
            raise PlanningError(
                f"the approach needs {abs(tau[k, j]):.3g} N m at joint {j + 1} at "
                f"t = {tc[k]:.3f} s, beyond its limit tau_max = {tmax[j]:g} N m "
                "(lengthen the approach or lower the debris' speed)", cause="torque")

    # -- the path must not go through the debris before the grasp --
    early = tc <= t_capture - clearance_window
    if early.any():
        d = np.linalg.norm(p_c[early] - debris.centre_at(tc[early]), axis=1) - debris.radius
        k = int(np.argmin(d))
        clearance = float(d[k])
        if clearance < -penetration_tol:
            raise PlanningError(
                f"the approach path goes through the debris at t = {tc[early][k]:.3f} s "
                f"({-clearance * 100:.1f} cm inside its rim): move the grasp point to the "
                "side facing the chaser or change q0", cause="clearance")
    else:
        clearance = math.nan
    p_d, v_d, _ = eval_poly(coef, t)
    length = float(np.sum(np.linalg.norm(np.diff(p_d, axis=0), axis=1)))
    return ApproachPlan(t=t, q=q.copy(), qd=qd.copy(), qdd=qdd, base=Zf[:, 0:3].copy(),
                        ee_path=p_d, ee_velocity=v_d, ee=ee_c, t_plan=tc, tau=tau, x0=x0,
                        grasp_position=g, grasp_velocity=vg, position_error=pos_err,
                        velocity_error=vel_err, sigma_min=float(sig[0]),
                        clearance=clearance, path_length=length)
