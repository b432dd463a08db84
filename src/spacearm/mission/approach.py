"""The 3-D approach: a free-floating arm's gripper meets a tumbling target's
fixture at the capture time, in pose and in velocity.

1. **Goal.**  The fixture's predicted motion (from the truth or from the
   estimator's latest estimate, :class:`FixtureMotion`) gives the gripper's
   goal frame: its origin on the fixture's origin, its x axis (the approach
   axis, the tool's) along the fixture's approach direction (the fixture
   frame's -x), its z along the fixture's axis.  Its twist is the fixture's:
   the grasp point's velocity and the target's angular velocity, so the
   relative velocity is zero.  Over the final ``approach_time`` the goal slides
   in along the fixture's normal from ``approach_distance`` out.

2. **Reference.**  A pose path that blends from the gripper at rest at t = 0
   into the goal's motion with a quintic smoothstep ``s`` (s, s', s'' zero at
   both ends): ``p = p_prev + s (p_goal - p_prev)`` and
   ``R = Exp(s Log(R_goal R_prev^T)) R_prev``, with its twist by the left
   Jacobian of SO(3).  At t_c it is the goal's pose and twist exactly.  A
   re-plan at t_k blends the current reference into the newest prediction over
   [t_k, t_c] the same way, continuous to the second derivative at t_k.

3. **Joint references.**  The servicer starts at rest and nothing external
   acts on it, so its momentum stays zero: the base moves as ``-Hbb^-1 Hbm qd``
   and the gripper's twist is ``J* qd`` with Umetani and Yoshida's generalized
   Jacobian (the base's recoil included).  Closed-loop inverse kinematics on
   the 6-D twist, ``qd = J*^+ (xi_d + K e)`` (least norm for a redundant arm;
   ``e`` the position error and the rotation vector of ``R_d R^T``), integrated
   by RK4 with the base's pose alongside.

4. **Pre-flight checks** (each a one-line :class:`PlanningError` whose
   ``cause`` is the check's key): ``reach``, ``singular``, ``ik``, ``limits``
   (URDF position and velocity limits, and the scenario's safe region),
   ``torque`` (H* qdd + c* against the URDF's effort), ``clearance`` (the arm
   through the target's envelope, the uniform box of its inertia).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation

from spacearm.fields import Field
from spacearm.mission.planning import PlanningError, chain_to
from spacearm.mission.target import Fixture, Target, advance, skew
from spacearm.simulation import JointLimits

# the gripper's axes in the fixture frame: x_g = -x_f (moving in), z_g = z_f
GRIP_IN_FIXTURE = np.diag([-1.0, -1.0, 1.0])


def smoothstep(t, a: float, b: float) -> tuple[float, float]:
    """(s, s') of the quintic 10u^3 - 15u^4 + 6u^5, u = (t - a) / (b - a)
    clipped to [0, 1]."""
    if b <= a:
        return (1.0, 0.0) if t >= b else (0.0, 0.0)
    u = min(max((t - a) / (b - a), 0.0), 1.0)
    return u ** 3 * (10.0 + u * (-15.0 + 6.0 * u)), 30.0 * u * u * (1.0 - u) ** 2 / (b - a)


def smoothsteps(t: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`smoothstep` at many times (the same arithmetic)."""
    t = np.asarray(t, float)
    if b <= a:
        return np.where(t >= b, 1.0, 0.0), np.zeros_like(t)
    u = np.clip((t - a) / (b - a), 0.0, 1.0)
    return u ** 3 * (10.0 + u * (-15.0 + 6.0 * u)), 30.0 * u * u * (1.0 - u) ** 2 / (b - a)


def left_jacobians(x: np.ndarray) -> np.ndarray:
    """:func:`left_jacobian` of many rotation vectors (n, 3) -> (n, 3, 3)."""
    th = np.linalg.norm(x, axis=1)
    X = np.zeros((len(x), 3, 3))
    X[:, 0, 1], X[:, 0, 2], X[:, 1, 2] = -x[:, 2], x[:, 1], -x[:, 0]
    X[:, 1, 0], X[:, 2, 0], X[:, 2, 1] = x[:, 2], -x[:, 1], x[:, 0]
    XX = X @ X
    small = th < 1e-6
    ts = np.where(small, 1.0, th)
    a = np.where(small, 0.5, (1.0 - np.cos(ts)) / ts ** 2)
    b = np.where(small, 1.0 / 6.0, (ts - np.sin(ts)) / ts ** 3)
    return np.eye(3) + a[:, None, None] * X + b[:, None, None] * XX


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors (np.cross's arithmetic, without its overhead)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def quat_matrix(q) -> np.ndarray:
    """The rotation (3, 3) of a quaternion (x, y, z, w), normalised first
    (scipy's ``Rotation.from_quat(q).as_matrix()``, for one rotation)."""
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
                     [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
                     [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)]])


def rotvec(R) -> np.ndarray:
    """The rotation vector of a rotation matrix (scipy's
    ``Rotation.from_matrix(R).as_rotvec()`` for one rotation: through the
    quaternion, the largest of its four candidates first)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R.tolist()
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        w = 0.5 * math.sqrt(1.0 + tr)
        x, y, z = (m21 - m12) / (4.0 * w), (m02 - m20) / (4.0 * w), (m10 - m01) / (4.0 * w)
    elif m00 >= m11 and m00 >= m22:
        x = 0.5 * math.sqrt(1.0 + m00 - m11 - m22)
        w, y, z = (m21 - m12) / (4.0 * x), (m01 + m10) / (4.0 * x), (m02 + m20) / (4.0 * x)
    elif m11 >= m22:
        y = 0.5 * math.sqrt(1.0 - m00 + m11 - m22)
        w, x, z = (m02 - m20) / (4.0 * y), (m01 + m10) / (4.0 * y), (m12 + m21) / (4.0 * y)
    else:
        z = 0.5 * math.sqrt(1.0 - m00 - m11 + m22)
        w, x, y = (m10 - m01) / (4.0 * z), (m02 + m20) / (4.0 * z), (m12 + m21) / (4.0 * z)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    if s == 0.0:
        return np.zeros(3)
    angle = 2.0 * math.atan2(s, w)
    return np.array([x, y, z]) * (angle / s)


def expmap(x) -> np.ndarray:
    """Exp of a rotation vector (Rodrigues; scipy's
    ``Rotation.from_rotvec(x).as_matrix()`` for one rotation)."""
    th = math.sqrt(float(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]))
    X = skew(x)
    if th < 1e-8:
        return np.eye(3) + X + 0.5 * X @ X
    return np.eye(3) + (math.sin(th) / th) * X + ((1.0 - math.cos(th)) / th ** 2) * X @ X


def left_jacobian(x: np.ndarray) -> np.ndarray:
    """J_l of SO(3): d/dt Exp(x) = [J_l(x) x']^ Exp(x)."""
    th = float(np.linalg.norm(x))
    X = skew(x)
    if th < 1e-6:
        return np.eye(3) + 0.5 * X + X @ X / 6.0
    return (np.eye(3) + (1.0 - math.cos(th)) / th ** 2 * X
            + (th - math.sin(th)) / th ** 3 * X @ X)


def envelope(target: Target) -> tuple[np.ndarray, np.ndarray]:
    """The target's envelope: the uniform box with its mass and principal
    moments, (half sizes (3,), principal axes (3, 3) in the body frame), centred
    on the centre of mass (``a_i^2 = 6 (I_j + I_k - I_i) / m``)."""
    ev, V = target.principal()
    s = ev.sum()
    half = 0.5 * np.sqrt(np.maximum(6.0 * (s - 2.0 * ev) / target.mass, 0.0))
    return half, V


def box_distance(points: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance of points (..., 3) in a box's frame to the box."""
    d = np.abs(points) - half
    out = np.linalg.norm(np.maximum(d, 0.0), axis=-1)
    return out + np.minimum(d.max(axis=-1), 0.0)


class FixtureMotion:
    """A target's motion as a prediction: from the state (com, velocity, quat,
    rate) at ``t0`` under the torque-free model with ``inertia`` (the truth's
    or the estimator's), the fixture's goal frame and twist at any time.

    The attitude is integrated once on a grid of ``step`` [s] (RKMK4,
    :func:`spacearm.mission.target.advance`); between nodes it is advanced from
    the node before.
    """

    def __init__(self, target: Target, fixture: Fixture, t0: float, com, velocity, quat,
                 rate, t_end: float, inertia=None, step: float = 0.05) -> None:
        self.target, self.fixture = target, fixture
        self.t0 = float(t0)
        self.com0 = np.asarray(com, float).copy()
        self.velocity = np.asarray(velocity, float).copy()
        I = target.inertia if inertia is None else np.asarray(inertia, float)
        self.I9 = I.reshape(9).copy()
        self.Iinv9 = np.linalg.inv(I).reshape(9).copy()
        n = max(1, math.ceil((t_end - self.t0) / step - 1e-9)) + 1
        self.step = float(step)
        self.sub = max(1, math.ceil(step * float(np.linalg.norm(rate)) / 0.01))
        Q = np.empty((n + 1, 4))
        W = np.empty((n + 1, 3))
        q, w = np.asarray(quat, float).copy(), np.asarray(rate, float).copy()
        Q[0], W[0] = q, w
        for k in range(n):
            advance(self.I9, self.Iinv9, q, w, self.step / self.sub, self.sub)
            Q[k + 1], W[k + 1] = q, w
        self.Q, self.W = Q, W

    @classmethod
    def truth(cls, target: Target, fixture: Fixture, t_end: float) -> FixtureMotion:
        return cls(target, fixture, 0.0, target.position, target.velocity, target.attitude,
                   target.rate, t_end)

    @classmethod
    def from_estimate(cls, target: Target, fixture: Fixture, filt, est,
                      t_end: float) -> FixtureMotion:
        """The prediction from an estimator's estimate (its own inertia, with
        the estimated ratios if it estimates them)."""
        return cls(target, fixture, est.t, est.com, est.velocity, est.quat, est.rate, t_end,
                   inertia=filt.inertia_of(est))

    def attitude(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R body -> world (3, 3), body rate (3,)) at time t >= t0."""
        q, w = self._state(t)
        return quat_matrix(q), w

    def _state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(quaternion, body rate) at t: the tabulated node before t, advanced."""
        x = (t - self.t0) / self.step
        k = min(max(int(math.floor(x)), 0), self.Q.shape[0] - 1)
        q, w = self.Q[k].copy(), self.W[k].copy()
        dt = t - (self.t0 + k * self.step)
        if abs(dt) > 1e-15:
            m = max(1, math.ceil(abs(dt) / self.step * self.sub))
            advance(self.I9, self.Iinv9, q, w, dt / m, m)
        return q, w

    def attitudes(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`attitude` at many times: (R (n, 3, 3), body rates (n, 3))."""
        Q, W = np.empty((len(times), 4)), np.empty((len(times), 3))
        for i, t in enumerate(np.asarray(times, float)):
            Q[i], W[i] = self._state(float(t))
        return Rotation.from_quat(Q).as_matrix(), W

    def goals(self, times: np.ndarray, t_c: float, distance: float = 0.0,
              duration: float = 0.0):
        """:meth:`goal` at many times: (p (n, 3), R (n, 3, 3), v, w (n, 3))."""
        t = np.asarray(times, float)
        R, w = self.attitudes(t)
        arm = R @ (self.fixture.position - self.target.com)
        wv = np.einsum("nij,nj->ni", R, w)
        p = self.com0 + (t - self.t0)[:, None] * self.velocity + arm
        v = self.velocity + np.cross(wv, arm)
        F = R @ self.fixture.rotation
        if distance > 0.0:
            s, ds = smoothsteps(t, t_c - duration, t_c)
            n = F[:, :, 0]
            lam = (distance * (1.0 - s))[:, None]
            p = p + lam * n
            v = v + lam * np.cross(wv, n) - (distance * ds)[:, None] * n
        return p, F @ GRIP_IN_FIXTURE, v, wv

    def fixture_state(self, t: float):
        """World (position, velocity, frame (3, 3), angular velocity) of the
        fixture at t."""
        R, w = self.attitude(t)
        arm = R @ (self.fixture.position - self.target.com)
        wv = R @ w
        pos = self.com0 + (t - self.t0) * self.velocity + arm
        return pos, self.velocity + _cross(wv, arm), R @ self.fixture.rotation, wv

    def goal(self, t: float, t_c: float, distance: float = 0.0, duration: float = 0.0):
        """The gripper's goal (p, R, v, w) at t: on the fixture, its approach
        axis along the fixture's, ``distance`` out along the fixture's normal
        until the last ``duration`` seconds before t_c, then sliding in."""
        p, v, F, w = self.fixture_state(t)
        if distance > 0.0:
            s, ds = smoothstep(t, t_c - duration, t_c)
            n = F[:, 0]
            lam = distance * (1.0 - s)
            p = p + lam * n
            v = v + lam * _cross(w, n) - distance * ds * n
        return p, F @ GRIP_IN_FIXTURE, v, w


class PoseReference:
    """The gripper's reference: at rest at (p0, R0), blended into one goal
    motion after another (see the module's docstring)."""

    def __init__(self, p0, R0, t_c: float) -> None:
        self.p0, self.R0 = np.asarray(p0, float), np.asarray(R0, float)
        self.t_c = float(t_c)
        self.layers: list[tuple[float, Callable]] = []
        self._memo: dict[float, tuple] = {}

    def add(self, t_k: float, goal: Callable, goals: Callable | None = None) -> None:
        """From t_k on, blend into ``goal(t) -> (p, R, v, w)`` (``goals``, if
        given, the same at many times, for :meth:`tabulate`)."""
        self.layers.append((float(t_k), goal))
        self._batch = getattr(self, "_batch", []) + [goals]
        # the reference after t_k changes; before (and at) t_k it does not
        self._memo = {t: r for t, r in self._memo.items() if t <= t_k}

    def __call__(self, t: float):
        """(p, R, v, w) at t (memoised: RK4's middle stages and a step's end,
        the next step's start, ask for the same times; :meth:`tabulate`
        fills the memo at once)."""
        t = float(t)
        got = self._memo.get(t)
        if got is None:
            got = self._memo[t] = self._evaluate(t)
        if isinstance(got, PlanningError):
            raise got
        p, R, v, w = got
        return p.copy(), R.copy(), v.copy(), w.copy()

    def tabulate(self, times) -> None:
        """Evaluate the reference at all ``times`` at once (vectorised over
        time, the same arithmetic as :meth:`_evaluate` per time) into the
        memo; needs every layer's ``goals``.  A time whose reference fails a
        check keeps its error, raised when that time is asked for."""
        batch = getattr(self, "_batch", [])
        if len(batch) != len(self.layers) or any(g is None for g in batch):
            return
        T = np.unique(np.asarray(times, float))
        n = len(T)
        p, R = np.tile(self.p0, (n, 1)), np.tile(self.R0, (n, 1, 1))
        v, w = np.zeros((n, 3)), np.zeros((n, 3))
        bad = np.full(n, np.nan)
        before = None
        for (t_k, _), goals in zip(self.layers, batch):
            on = T > t_k          # the layers' t_k increase: "on" only shrinks
            if not on.any():
                break
            idx = np.nonzero(on)[0]
            s, ds = smoothsteps(T[idx], t_k, self.t_c)
            s3, ds3 = s[:, None], ds[:, None]
            pg, Rg, vg, wg = goals(T[idx])
            if before is None:
                pa, Ra, va, wa = p[idx], R[idx], v[idx], w[idx]
            else:
                pa, Ra, va, wa = (a[idx] for a in before)
            v[idx] = v[idx] + ds3 * (pg - pa) + s3 * (vg - va)
            p[idx] = p[idx] + s3 * (pg - pa)
            D = Rg @ np.transpose(Ra, (0, 2, 1))
            psi = Rotation.from_matrix(D).as_rotvec()
            turn = np.linalg.norm(psi, axis=1)
            hit = (turn > math.pi - 1e-3) & np.isnan(bad[idx])
            bad[idx[hit]] = turn[hit]
            rhs = wg - np.einsum("nij,nj->ni", D, wa)
            dpsi = np.linalg.solve(left_jacobians(psi), rhs[:, :, None])[:, :, 0]
            x = s3 * psi
            E = Rotation.from_rotvec(x).as_matrix()
            w[idx] = np.einsum("nij,nj->ni", left_jacobians(x), ds3 * psi + s3 * dpsi) \
                + np.einsum("nij,nj->ni", E, w[idx])
            R[idx] = E @ R[idx]
            full = [np.full((n, 3), np.nan), np.full((n, 3, 3), np.nan), np.full((n, 3), np.nan),
                    np.full((n, 3), np.nan)]
            for a, g in zip(full, (pg, Rg, vg, wg)):
                a[idx] = g
            before = full
        for i, t in enumerate(T.tolist()):
            if not np.isnan(bad[i]):
                self._memo[t] = PlanningError(
                    f"reach: the gripper must turn {math.degrees(bad[i]):.0f} deg at t = "
                    f"{t:.3f} s, half a turn or more, to its goal; change q0 or t_capture",
                    cause="reach")
            else:
                self._memo[t] = (p[i], R[i], v[i], w[i])

    def _evaluate(self, t: float):
        p, R = self.p0.copy(), self.R0.copy()
        v, w = np.zeros(3), np.zeros(3)
        before = None    # the previous goal at t: a re-plan blends in the change
        for t_k, goal in self.layers:
            if t <= t_k:
                break
            s, ds = smoothstep(t, t_k, self.t_c)
            g = goal(t)
            pa, Ra, va, wa = (p, R, v, w) if before is None else before
            pg, Rg, vg, wg = g
            v = v + ds * (pg - pa) + s * (vg - va)
            p = p + s * (pg - pa)
            D = Rg @ Ra.T
            psi = rotvec(D)
            if float(np.linalg.norm(psi)) > math.pi - 1e-3:
                raise PlanningError(
                    f"reach: the gripper must turn {math.degrees(np.linalg.norm(psi)):.0f} "
                    f"deg at t = {t:.3f} s, half a turn or more, to its goal; change q0 or "
                    "t_capture", cause="reach")
            dpsi = np.linalg.solve(left_jacobian(psi), wg - D @ wa)
            x = s * psi
            E = expmap(x)
            w = left_jacobian(x) @ (ds * psi + s * dpsi) + E @ w
            R = E @ R
            before = g
        return p, R, v, w


@dataclass
class Approach3DSettings:
    """The scenario keys of a 3-D approach (``[approach]``)."""

    t_capture: float
    replan_rate: float = 1.0          # [Hz]; 0: plan once from the first estimate
    replan_stop: float = 1.0          # [s] before t_c: the last re-plan
    plan_step: float = 0.02           # [s] the inverse kinematics' RK4 step
    ik_gain: float = 10.0             # [1/s]
    posture_gain: float = 1.0         # [1/s] the self-motion towards q0 (redundant arms)
    min_sigma: float = 0.02           # of J* with linear rows / reach
    reach_margin: float = 0.02
    approach_distance: float = 0.3    # [m]
    approach_time: float = 3.0        # [s]
    clearance: float = 0.05           # [m] around the target's envelope
    gripper: str = "end_effector"
    fixture: str | None = None
    hold_time: float = 0.0            # [s] the reference follows the goal after t_c
    tau_max: float | tuple = math.inf  # [N m], on top of the URDF's effort
    limits: JointLimits = field(default_factory=JointLimits)


APPROACH_FIELDS: dict[str, Field] = {
    "t_capture": Field("float", lo=0.0, lo_open=True, hi=1e4, doc="capture time t_c [s]"),
    "replan_rate": Field("float", 1.0, lo=0.0, hi=100.0,
                         doc="re-plans from the estimate per second (0: once)"),
    "replan_stop": Field("float", 1.0, lo=0.0, hi=1e4,
                         doc="no re-plan in the last replan_stop seconds [s]"),
    "plan_step": Field("float", 0.02, lo=1e-4, hi=1.0, doc="inverse kinematics step [s]"),
    "ik_gain": Field("float", 10.0, lo=0.0, hi=1e3, doc="CLIK gain K [1/s]"),
    "posture_gain": Field("float", 1.0, lo=0.0, hi=1e3,
                          doc="self-motion towards the initial posture [1/s]"),
    "min_sigma": Field("float", 0.02, lo=0.0, hi=1.0,
                       doc="smallest singular value of J* (linear rows / reach)"),
    "reach_margin": Field("float", 0.02, lo=0.0, hi=0.5, doc="share of the reach kept"),
    "approach_distance": Field("float", 0.3, lo=0.0, hi=10.0,
                               doc="stand-off along the fixture's normal [m]"),
    "approach_time": Field("float", 3.0, lo=0.0, hi=1e3,
                           doc="final straight-in approach [s]"),
    "clearance": Field("float", 0.05, lo=0.0, hi=10.0,
                       doc="margin around the target's envelope [m]"),
    "hold_time": Field("float", 0.0, lo=0.0, hi=1e3,
                       doc="the reference keeps following the fixture after t_c [s]"),
    "gripper": Field("str", "end_effector", doc="the gripper link"),
    "fixture": Field("str", doc="the fixture to grasp (default: the first)"),
}


def approach_from_table(table: dict, source: str = "<scenario>") -> Approach3DSettings:
    """:class:`Approach3DSettings` from an ``[approach]`` table (one-line
    errors naming the key)."""
    from spacearm.scenarios.schema import ScenarioError, validate

    t = validate({"approach": table}, {"approach": APPROACH_FIELDS}, source)["approach"]
    if "t_capture" not in t:
        raise ScenarioError(f"{source}: [approach] t_capture: required (the capture time [s])")
    return Approach3DSettings(**t)


@dataclass
class Approach3DPlan:
    """A planned 3-D approach on the controller's grid ``t`` (0 .. t_c, then
    ``hold_time`` following the fixture; ``i_capture`` indexes t_c in ``t``).

    ``q, qd, qdd`` (N, n) the joint references, ``base`` (N, 7) the free base's
    pose they imply at zero momentum; ``t_plan``, ``z``, ``zd`` the inverse
    kinematics' own grid, configurations and their rates; ``tau`` (M, n) the
    nominal torque along it; ``goal`` the gripper's goal at t_c from the last
    prediction (p, R, v, w); ``replans`` the re-plan times; ``errors`` the
    reference's miss of that goal at t_c (position [m], axis [rad], velocity
    [m/s], angular velocity [rad/s]); ``sigma_min``, ``clearance`` [m]."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    base: np.ndarray
    t_plan: np.ndarray
    z: np.ndarray
    zd: np.ndarray
    tau: np.ndarray
    x0: np.ndarray
    goal: tuple
    replans: np.ndarray
    errors: dict
    sigma_min: float
    clearance: float
    i_capture: int = -1

    def summary(self) -> dict:
        return {"t_capture_s": float(self.t[self.i_capture]), "replans": len(self.replans),
                **{k: float(v) for k, v in self.errors.items()},
                "sigma_min": self.sigma_min, "target_clearance_m": self.clearance,
                "peak_reference_torque_Nm": np.abs(self.tau).max(axis=0).tolist()}


class _Kinematics:
    """The gripper's pose and J* (6, n) at zero momentum, by the Robot API."""

    def __init__(self, model, gripper: str, scale: float) -> None:
        self.model, self.gripper, self.scale = model, gripper, scale
        self.nb, self.nqb = model.n_base, model.base_type.nq
        self.qdot = model.base_type.qdot

    def eval(self, z):
        m, nb = self.model, self.nb
        T = m.frame_pose(z, self.gripper)
        J = m.jacobian(z, self.gripper)
        H = m.mass_matrix(z)
        X = np.linalg.solve(H[:nb, :nb], H[:nb, nb:])
        return T[:3, 3], T[:3, :3], J[:, nb:] - J[:, :nb] @ X, X

    def rates(self, z, qd, X):
        return np.concatenate([self.qdot(z[:self.nqb], -X @ qd), qd])


def _sigma(Js: np.ndarray, scale: float) -> float:
    A = Js.copy()
    A[:3] /= scale
    return float(np.linalg.svd(A, compute_uv=False)[-1])


def plan_approach_3d(model, q0, target: Target, settings: Approach3DSettings, step: float,
                     predict: Callable[[float], FixtureMotion] | None = None,
                     base_pose=None) -> Approach3DPlan:
    """Plan ``model``'s (free base) gripper onto ``target``'s fixture at
    ``settings.t_capture``.

    ``predict(t_k)`` gives the fixture's motion as predicted from the estimate
    available at t_k (a :class:`FixtureMotion`); it is called at 0 and at every
    re-plan time ``k / replan_rate < t_c - replan_stop``.  Default: the truth
    (a noise-free plan).  ``step`` is the controller's sample time; t_c must
    be a whole number of it.  Raises :class:`PlanningError` (``cause`` the
    check's key) before anything runs when a check fails.
    """
    if model.base != "free":
        raise PlanningError(f"model: a 3-D capture needs a free base, this robot's is "
                            f"{model.base}", cause="base")
    st = settings
    tc = float(st.t_capture)
    n = int(round(tc / step))
    if n < 2 or abs(n * step - tc) > 1e-9 * max(tc, 1.0):
        raise PlanningError(f"t_capture: expected a whole number (>= 2) of control samples "
                            f"of {step:g} s, got {tc:g} s", cause="t_capture")
    fixture = target.fixture(st.fixture)
    if predict is None:
        truth = FixtureMotion.truth(target, fixture, tc + st.hold_time + 1.0)

        def predict(t_k: float, _m=truth) -> FixtureMotion:
            return _m
    nj, nqb, nq = model.n_joints, model.base_type.nq, model.nq
    x0 = model.start_state(np.asarray(q0, float), np.zeros(nj))
    if base_pose is not None:
        x0[:nqb] = np.asarray(base_pose, float)
    z0 = x0[:nq]
    da, dt_a = st.approach_distance, st.approach_time
    motion = predict(0.0)

    def goal_of(m):
        return lambda t: m.goal(t, tc, da, dt_a)

    def goals_of(m):
        if not hasattr(m, "goals"):
            return None
        return lambda times: m.goals(times, tc, da, dt_a)

    # -- reach: the goal at t_c from the shoulder at t = 0 --
    chain = chain_to(model, st.gripper)
    pts = np.array([model.frame_pose(z0, link)[:3, 3] for link in chain]
                   + [model.frame_pose(z0, st.gripper)[:3, 3]])
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    reach = float(lengths.sum())
    g_c = motion.goal(tc, tc, da, dt_a)
    dist = float(np.linalg.norm(g_c[0] - pts[0]))
    if dist > (1.0 - st.reach_margin) * reach:
        raise PlanningError(
            f"reach: the fixture {fixture.name!r} at t_c = {tc:g} s is {dist:.3f} m from the "
            f"shoulder; the arm reaches {reach:.3f} m less {100 * st.reach_margin:g} % "
            "(change t_capture, q0 or the target's position)", cause="reach")

    kin = _Kinematics(model, st.gripper, reach)
    p0, R0, _, _ = kin.eval(z0)
    ref = PoseReference(p0, R0, tc)
    ref.add(0.0, goal_of(motion), goals_of(motion))
    replans = [0.0]
    if st.replan_rate > 0:
        k = 1
        while k / st.replan_rate < tc - st.replan_stop - 1e-9:
            replans.append(k / st.replan_rate)
            k += 1

    sig = [math.inf]
    K = st.ik_gain
    q_rest = z0[nqb:].copy()

    def f(t: float, z: np.ndarray) -> np.ndarray:
        p, R, Js, X = kin.eval(z)
        s = _sigma(Js, reach)
        if s < st.min_sigma:
            raise PlanningError(
                f"singular: the approach nears a singular configuration at t = {t:.3f} s "
                f"(smallest singular value of J* {s:.3g} < min_sigma = {st.min_sigma:g}); "
                "change q0 or t_capture", cause="singular")
        sig[0] = min(sig[0], s)
        pd, Rd, vd, wd = ref(t)
        e_r = rotvec(Rd @ R.T)
        xi = np.concatenate([vd + K * (pd - p), wd + K * e_r])
        Jp = np.linalg.pinv(Js)
        qd = Jp @ xi
        if st.posture_gain > 0.0:   # the self-motion: towards the initial posture
            qd += st.posture_gain * (q_rest - z[nqb:] - Jp @ (Js @ (q_rest - z[nqb:])))
        return kin.rates(z, qd, X)

    mc = max(1, math.ceil(tc / st.plan_step - 1e-9))     # a node at t_c
    h = tc / mc
    m = mc + math.ceil(st.hold_time / h - 1e-9)          # then following the goal
    tp = h * np.arange(m + 1)
    Z = np.empty((m + 1, nq))
    Zd = np.empty((m + 1, nq))
    Z[0] = z = z0.copy()
    # the re-plans: the newest estimate's prediction, blended in from the
    # first node at or after its time (the predictions need nothing of the
    # plan, so all of them come first, and the reference is tabulated at
    # every stage time at once)
    nxt = 1
    for k in range(m):
        while nxt < len(replans) and replans[nxt] <= tp[k] + 1e-12:
            motion = predict(replans[nxt])
            ref.add(tp[k], goal_of(motion), goals_of(motion))
            nxt += 1
    ref.tabulate(np.concatenate([tp, tp[:-1] + 0.5 * h]))
    for k in range(m):
        k1 = f(tp[k], z)
        Zd[k] = k1
        k2 = f(tp[k] + 0.5 * h, z + 0.5 * h * k1)
        k3 = f(tp[k] + 0.5 * h, z + 0.5 * h * k2)
        k4 = f(tp[k + 1], z + h * k3)
        z = z + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        z[3:7] /= np.linalg.norm(z[3:7])
        Z[k + 1] = z
    Zd[m] = f(tp[m], z)
    replans = np.array(replans[:nxt])

    # -- how the reference meets its goal at t_c, and follows its path --
    goal = ref(tc)
    p, R, Js, _ = kin.eval(Z[mc])
    tw = Js @ Zd[mc, nqb:]
    errors = {"position_error_m": float(np.linalg.norm(p - goal[0])),
              "axis_error_rad": float(math.atan2(np.linalg.norm(np.cross(R[:, 0], goal[1][:, 0])),
                                                 float(R[:, 0] @ goal[1][:, 0]))),
              "attitude_error_rad": float(np.linalg.norm(
                  Rotation.from_matrix(goal[1] @ R.T).as_rotvec())),
              "velocity_error_m_s": float(np.linalg.norm(tw[:3] - goal[2])),
              "rate_error_rad_s": float(np.linalg.norm(tw[3:] - goal[3]))}
    path_err = max(float(np.linalg.norm(kin.eval(Z[k])[0] - ref(tp[k])[0]))
                   for k in range(0, m + 1, max(1, m // 50)))
    if path_err > 1e-2:
        raise PlanningError(f"ik: the inverse kinematics could not follow the approach "
                            f"path (error up to {path_err:.3g} m); raise ik_gain or lower "
                            "plan_step", cause="ik")

    # -- joint limits: the URDF's positions and rates, the scenario's safe region --
    tree = model.tree
    lo, hi = st.limits.bounds(nj)
    lo, hi = np.maximum(lo, tree.lower), np.minimum(hi, tree.upper)
    qj, qdj = Z[:, nqb:], Zd[:, nqb:]
    for j in range(nj):
        bad = np.nonzero((qj[:, j] < lo[j]) | (qj[:, j] > hi[j]))[0]
        if bad.size:
            k = bad[0]
            raise PlanningError(
                f"limits: joint {model.joint_names[j]!r} leaves "
                f"[{math.degrees(lo[j]):.4g}, {math.degrees(hi[j]):.4g}] deg at t = {tp[k]:.3f} s "
                f"({math.degrees(qj[k, j]):.2f} deg)", cause="limits")
        bad = np.nonzero(np.abs(qdj[:, j]) > tree.velocity[j])[0]
        if bad.size:
            k = bad[0]
            raise PlanningError(
                f"limits: joint {model.joint_names[j]!r} needs {abs(qdj[k, j]):.3g} rad/s at "
                f"t = {tp[k]:.3f} s, beyond its velocity limit {tree.velocity[j]:g} rad/s "
                "(lengthen t_capture)", cause="limits")

    # -- torque: H* qdd + c* at zero momentum --
    spline = CubicHermiteSpline(tp, Z, Zd, axis=0)
    qdd_p = spline(tp, 2)[:, nqb:]
    tau = np.empty((m + 1, nj))
    for k in range(m + 1):
        H, c = model.generalized_dynamics(Z[k], Zd[k, nqb:])
        tau[k] = H @ qdd_p[k] + c
    tmax = np.minimum(np.broadcast_to(np.asarray(st.tau_max, float), (nj,)), tree.effort)
    for j in range(nj):
        bad = np.nonzero(np.abs(tau[:, j]) > tmax[j])[0]
        if bad.size:
            k = bad[0]
            raise PlanningError(
                f"torque: the approach needs {abs(tau[k, j]):.3g} N m at joint "
                f"{model.joint_names[j]!r} at t = {tp[k]:.3f} s, beyond tau_max = "
                f"{tmax[j]:g} N m (lengthen t_capture)", cause="torque")

    # -- clearance: the arm outside the target's envelope (the final approach's
    #    tool segment excepted, which reaches into the fixture) --
    half, V = envelope(target)
    links = chain + [st.gripper]
    final = tp >= tc - dt_a - 1e-12
    u = np.linspace(0.0, 1.0, 6)
    near = (math.inf, 0.0)
    for k in range(0, m + 1, max(1, int(round(0.1 / h)))):
        pts = np.array([model.frame_pose(Z[k], link)[:3, 3] for link in links])
        seg = pts[:-1, None, :] + u[None, :, None] * (pts[1:] - pts[:-1])[:, None, :]
        if final[k]:
            seg = seg[:-1]
        Rt, _ = motion.attitude(tp[k])
        c = motion.com0 + (tp[k] - motion.t0) * motion.velocity
        body = (seg.reshape(-1, 3) - c) @ Rt @ V    # principal axes of the body
        near = min(near, (float(box_distance(body, half).min()), float(tp[k])))
    clearance = near[0]
    if clearance < st.clearance:
        where = "through" if clearance < 0 else "near"
        raise PlanningError(
            f"clearance: the arm passes {where} the target's envelope, {clearance:.3f} m from "
            f"it at t = {near[1]:.3f} s (clearance = {st.clearance:g} m); change q0, the "
            "fixture or t_capture", cause="clearance")

    t = step * np.arange(n + int(round(st.hold_time / step)) + 1)
    t = t[t <= tp[-1] + 1e-12]
    Zf = spline(t)
    Zf[n] = Z[mc]
    Zf[:, 3:7] /= np.linalg.norm(Zf[:, 3:7], axis=1, keepdims=True)
    Zdf = spline(t, 1)
    Zdf[n] = Zd[mc]
    qdd = spline(t, 2)[:, nqb:]
    return Approach3DPlan(t=t, q=Zf[:, nqb:].copy(), qd=Zdf[:, nqb:].copy(), qdd=qdd,
                          base=Zf[:, :nqb].copy(), t_plan=tp, z=Z, zd=Zd, tau=tau, x0=x0,
                          goal=goal, replans=replans, errors=errors, sigma_min=float(sig[0]),
                          clearance=float(clearance), i_capture=n)


def predictor_from_track(target: Target, fixture: Fixture, filt, track, prior,
                         t_end: float) -> Callable[[float], FixtureMotion]:
    """``predict(t_k)`` of :func:`plan_approach_3d` from an estimator's track:
    the motion predicted from the estimate available at t_k."""
    def predict(t_k: float) -> FixtureMotion:
        est = track.at(t_k, prior)
        return FixtureMotion.from_estimate(target, fixture, filt, est, t_end)
    return predict
