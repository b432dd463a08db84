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
    """Zero-momentum kinematics of the chaser's gripper, by the Robot API: its
    position, the generalized Jacobian J* of its position rows and
    X = Hbb^-1 Hbm, the base's velocity per joint rate (``-X qd``)."""

    def __init__(self, model, gripper: str, dims: int) -> None:
        self.model, self.gripper, self.d = model, gripper, dims
        self.nb = model.n_base
        self.nqb = model.base_type.nq
        self.qdot = model.base_type.qdot

    def eval(self, z):
        """(gripper position (d,), J* (d, n), X (nb, n)) at the configuration z."""
        m, nb = self.model, self.nb
        p = m.frame_pose(z, self.gripper)[:self.d, 3]
        J = m.jacobian(z, self.gripper)[:self.d]
        H = m.mass_matrix(z)
        X = np.linalg.solve(H[:nb, :nb], H[:nb, nb:])
        Js = J[:, nb:] - J[:, :nb] @ X
        return p, Js, X

    def rates(self, z, qd, X) -> np.ndarray:
        """dz/dt of the zero-momentum motion with joint rates qd."""
        return np.concatenate([self.qdot(z[:self.nqb], -X @ qd), qd])


def _solve(Js: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Joint rates for the task velocity v: the inverse of a square J*, the
    least-norm solution of a redundant one."""
    if Js.shape[0] == Js.shape[1]:
        return np.linalg.solve(Js, v)
    return np.linalg.lstsq(Js, v, rcond=None)[0]


def _sigma_min(A: np.ndarray) -> float:
    """Smallest singular value of the task rows of J* (d <= n)."""
    if A.shape == (2, 2):   # in closed form (the paper's arm, every step of the plan)
        a, b, c, d = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
        s1 = a * a + b * b + c * c + d * d
        det = abs(a * d - b * c)
        disc = math.sqrt(max(s1 * s1 - 4 * det * det, 0.0))
        return math.sqrt(max(0.5 * (s1 - disc), 0.0))
    return float(np.linalg.svd(A, compute_uv=False)[-1])


def chain_to(robot, link: str) -> list[str]:
    """The links of the actuated joints from the root to ``link`` (the
    URDF's joint frame is its child link's frame)."""
    parents = dict(zip(robot.link_names, robot.parents))
    moving = set(robot.tree.joint_link)
    chain, name = [], link
    while name is not None:
        if name in moving:
            chain.append(name)
        name = parents[name]
    return chain[::-1]


def task_dims(robot) -> int:
    """The task space of a capture: the x-y plane for a robot that moves in
    it, 3-D positions on a free base."""
    return 2 if robot.base_type.in_plane else 3


@dataclass
class ApproachPlan:
    """The planned approach, on the controller's sample grid.

    Attributes
    ----------
    t : (N,) [s], from 0 to t_c
    q, qd, qdd : (N, n) joint references [rad], [rad/s], [rad/s^2]
    base : (N, nq_base) the base's configuration the reference implies (zero
        momentum): (x0, y0, th0) of a planar base, (x, y, z, qx, qy, qz, qw)
        of a free one
    ee_path, ee_velocity : (N, d) the task-space path the gripper follows
        (d = 2: the x-y plane; d = 3 on a free base)
    t_plan : (M,) the planner's own (coarser) integration grid [s]
    ee : (M, d) the gripper of the integrated configuration on it
    tau : (M, n) the torque the nominal model needs along it [N m]
    x0 : the chaser's initial state (zero momentum)
    grasp_position, grasp_velocity : (d,) the grasp point at t_c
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
    attitude_change: float = 0.0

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
            "base_attitude_change_deg": float(np.degrees(self.attitude_change)),
        }


def _deg(q: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.1f}" for v in np.degrees(q)) + ")"


def plan_approach(model, q0, debris: Debris, t_capture: float, step: float, *,
                  gripper: str = "end_effector", limits: JointLimits | None = None,
                  tau_max=math.inf, base_pose=None, ik_gain: float = 20.0,
                  min_sigma: float = 0.05, reach_margin: float = 0.02,
                  clearance_window: float = 0.5, penetration_tol: float = 0.005,
                  plan_step: float = 0.01) -> ApproachPlan:
    """Plan the approach of ``model``'s gripper to ``debris``' grasp point.

    Parameters
    ----------
    model : Robot
        The chaser as the planner knows it (the controllers' nominal model), on
        a planar or free base.
    q0 : (n,) initial joint angles [rad]; the chaser starts at rest.
    debris : Debris
        The target; it moves in the world's x-y plane, at the height
        ``debris.plane_z`` (a free base reaches it in 3-D).
    t_capture : float
        t_c [s]; a whole number of ``step``.
    step : float
        Grid of the reference (the controller's sample time) [s].
    gripper : str
        The link whose frame origin grasps.
    limits : JointLimits, optional
        The joint safe region the reference must stay in.
    tau_max : actuator limits the nominal torque must respect [N m] (one, or one per joint).
    base_pose : the base's initial configuration (default: at the origin).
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
    if not model.base_type.floating:
        raise PlanningError("model: a capture needs a floating base (planar or free), "
                            f"this robot's is {model.base}", cause="base")
    limits = limits if limits is not None else JointLimits()
    n_joints = model.n_joints
    d = task_dims(model)
    n = int(round(t_capture / step))
    if n < 2 or abs(n * step - t_capture) > 1e-9 * max(t_capture, 1.0):
        raise PlanningError(f"t_capture: expected a whole number (>= 2) of control samples "
                            f"of {step:g} s, got {t_capture:g} s", cause="t_capture")
    t = step * np.arange(n + 1)
    q0 = np.asarray(q0, float)
    x0 = model.start_state(q0, np.zeros(n_joints))
    nqb = model.base_type.nq
    if base_pose is not None:
        x0[:nqb] = np.asarray(base_pose, float)
    g, vg, ag = (v[:d] for v in debris.grasp_point_3d(t_capture))

    # -- reach: the chain's links at t = 0 (the base recoil is checked by J*) --
    nq = model.nq
    z0 = x0[:nq]
    chain = chain_to(model, gripper)
    joints = np.array([model.frame_pose(z0, link)[:d, 3] for link in chain])
    points = np.vstack([joints, model.frame_pose(z0, gripper)[:d, 3]])
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    shoulder = joints[0]
    reach = float(np.sum(lengths))
    inner = max(0.0, 2.0 * float(np.max(lengths)) - reach)
    dist = float(np.linalg.norm(g - shoulder))
    where = "(" + ", ".join(f"{v:.3f}" for v in g) + ")"
    if dist > (1.0 - reach_margin) * reach:
        raise PlanningError(
            f"unreachable target: the grasp point at t_c = {t_capture:g} s, "
            f"{where} m, is {dist:.3f} m from the shoulder; the arm reaches "
            f"{reach:.3f} m (less a {100 * reach_margin:g} % margin)", cause="reach")
    if dist < inner + reach_margin * reach:
        raise PlanningError(
            f"unreachable target: the grasp point at t_c = {t_capture:g} s is {dist:.3f} m "
            f"from the shoulder, inside the arm's inner limit {inner:.3f} m", cause="reach")

    kin = _ZeroMomentum(model, gripper, d)
    ee0, _, _ = kin.eval(z0)
    coef = hermite_quintic(ee0, np.zeros(d), np.zeros(d), g, vg, ag, t_capture)

    # -- closed-loop inverse kinematics, RK4 on the grid --
    sig = [math.inf]

    def f(k_time: float, z: np.ndarray, pd_: np.ndarray, vd_: np.ndarray):
        ee, Js, X = kin.eval(z)
        s = _sigma_min(Js)
        if s < min_sigma:
            raise PlanningError(
                f"the approach passes near a singular configuration at t = {k_time:.3f} s "
                f"(q = {_deg(z[nqb:])} deg, smallest singular value of the "
                f"generalized Jacobian {s:.3g} < {min_sigma:g} m/rad): the target is at "
                "the edge of the reachable workspace", cause="singular")
        sig[0] = min(sig[0], s)
        qd = _solve(Js, vd_ + ik_gain * (pd_ - ee))
        return kin.rates(z, qd, X)

    # integrate on a grid of at most ``plan_step`` (the kinematics are smooth),
    # then interpolate q, qd (cubic Hermite) onto the controller's grid
    m = max(1, math.ceil(t_capture / plan_step - 1e-9))
    tc = np.linspace(0.0, t_capture, m + 1)
    h = tc[1] - tc[0]
    half = 0.5 * h
    p_c, v_c, _ = eval_poly(coef, tc)
    p_m, v_m, _ = eval_poly(coef, tc[:-1] + half)
    Z = np.empty((m + 1, nq))
    Zd = np.empty((m + 1, nq))
    Z[0] = z0
    z = Z[0].copy()
    unit = model.base_type.check is not None   # a quaternion: kept unit on the grid
    for k in range(m):
        k1 = f(tc[k], z, p_c[k], v_c[k])
        Zd[k] = k1
        k2 = f(tc[k] + half, z + half * k1, p_m[k], v_m[k])
        k3 = f(tc[k] + half, z + half * k2, p_m[k], v_m[k])
        k4 = f(tc[k + 1], z + h * k3, p_c[k + 1], v_c[k + 1])
        z = z + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        if unit:
            z[3:7] /= np.linalg.norm(z[3:7])
        Z[k + 1] = z
    Zd[m] = f(tc[m], z, p_c[m], v_c[m])
    spline = CubicHermiteSpline(tc, Z, Zd, axis=0)
    Zf = spline(t)
    Zf[-1] = Z[-1]
    Zdf = spline(t, 1)
    Zdf[-1] = Zd[-1]
    q, qd = Zf[:, nqb:], Zdf[:, nqb:]
    qdd = np.gradient(qd, step, axis=0, edge_order=2)

    # -- how well the reference meets the grasp point (kinematically) --
    ee_c = np.empty((m + 1, d))
    for k in range(m + 1):
        ee_c[k] = kin.eval(Z[k])[0]
    zf = Zf[-1].copy()
    if unit:
        zf[3:7] /= np.linalg.norm(zf[3:7])
    ee_end, Js_end, _ = kin.eval(zf)
    pos_err = float(np.linalg.norm(ee_end - g))
    vel_err = float(np.linalg.norm(Js_end @ qd[-1] - vg))
    ik_err = float(np.max(np.linalg.norm(ee_c - p_c, axis=1)))
    if ik_err > 1e-3:
        raise PlanningError(f"the inverse kinematics could not follow the approach path "
                            f"(error up to {ik_err:.3g} m)", cause="ik")

    # -- joint safe region --
    lo, hi = limits.bounds(n_joints)
    for j in range(n_joints):
        bad = np.nonzero((q[:, j] < lo[j]) | (q[:, j] > hi[j]))[0]
        if bad.size:
            k = bad[0]
            raise PlanningError(
                f"the approach reference leaves the safe region of joint {j + 1} "
                f"[{math.degrees(lo[j]):.4g}, {math.degrees(hi[j]):.4g}] deg at "
                f"t = {t[k]:.3f} s (q{j + 1} = {math.degrees(q[k, j]):.2f} deg)", cause="limits")

    # -- torque the nominal model needs: H* qdd + c* (zero momentum) --
    qdd_c = spline(tc, 2)[:, nqb:]
    qdd_c[-1] = qdd[-1]
    tau = np.empty((m + 1, n_joints))
    for k in range(m + 1):
        H, c = model.generalized_dynamics(Z[k], Zd[k, nqb:])
        tau[k] = H @ qdd_c[k] + c
    tmax = np.broadcast_to(np.asarray(tau_max, float), (n_joints,))
    for j in range(n_joints):
        bad = np.nonzero(np.abs(tau[:, j]) > tmax[j])[0]
        if bad.size:
            k = bad[0]
            raise PlanningError(
                f"the approach needs {abs(tau[k, j]):.3g} N m at joint {j + 1} at "
                f"t = {tc[k]:.3f} s, beyond its limit tau_max = {tmax[j]:g} N m "
                "(lengthen the approach or lower the debris' speed)", cause="torque")

    # -- the path must not go through the debris before the grasp (in its plane) --
    early = tc <= t_capture - clearance_window
    if early.any():
        dd = (np.linalg.norm(p_c[early][:, :2] - debris.centre_at(tc[early]), axis=1)
              - debris.radius)
        k = int(np.argmin(dd))
        clearance = float(dd[k])
        if clearance < -penetration_tol:
            raise PlanningError(
                f"the approach path goes through the debris at t = {tc[early][k]:.3f} s "
                f"({-clearance * 100:.1f} cm inside its rim): move the grasp point to the "
                "side facing the chaser or change q0", cause="clearance")
    else:
        clearance = math.nan
    p_d, v_d, _ = eval_poly(coef, t)
    length = float(np.sum(np.linalg.norm(np.diff(p_d, axis=0), axis=1)))
    turn = model.base_type.attitude(Zf[-1, :nqb], Zf[0, :nqb])
    return ApproachPlan(t=t, q=q.copy(), qd=qd.copy(), qdd=qdd, base=Zf[:, :nqb].copy(),
                        ee_path=p_d, ee_velocity=v_d, ee=ee_c, t_plan=tc, tau=tau, x0=x0,
                        grasp_position=g, grasp_velocity=vg, position_error=pos_err,
                        velocity_error=vel_err, sigma_min=float(sig[0]),
                        clearance=clearance, path_length=length, attitude_change=turn)
