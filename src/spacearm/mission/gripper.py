"""The 3-D grasp: the gripper's contact spheres against the fixture, on the
Robot's free-floating dynamics and the target's free-body motion, then a hold.

Bodies and forces
-----------------
* **The servicer and arm**: the Robot's articulated-body algorithm on a free
  base, with the joint torques of the controller plus the contact's wrench on
  the gripper link as generalized forces, ``tau + J(q)^T (f, t)`` (``J`` the
  link's 6 x nv Jacobian at its origin, world axes; ``t`` the torque about that
  origin): exactly the ABA with an external force on that link.
* **The target**: a free rigid body, its centre of mass, linear momentum,
  angular momentum about the centre of mass (world) and attitude (the state of
  :mod:`spacearm.mission.contact`), under the opposite wrench.
* **Contact** (:func:`spacearm.mission.contact.contact_forces`): the law of the
  ``[contact]`` table between the gripper's spheres (:class:`Gripper`: a palm
  behind the bar and two open jaws either side of it) and the fixture's bar or
  cylinder; the gripper link enters as a body whose "momentum" is its origin's
  velocity and whose "spin" its angular velocity (unit mass and inertia), so
  the law sees the true relative velocity at every contact point.
* **Hold** (after closure): once the bar's centre is inside the jaws (within
  ``capture_tolerance`` of the gripper's origin) and the relative speed below
  ``capture_speed``, the jaws close.  The hold is a **stiff compliant 6-DOF
  coupling**, a spring-damper on the relative pose (rest pose: the one at
  closure) and twist, force at the gripper's origin and the opposite force on
  the target at the same point, torques equal and opposite.  Chosen over a
  constraint because it keeps both bodies' equations as they are (the Robot's
  ABA, the free body) in one explicit fixed-step integrator shared with the
  contact phase, because its forces stay internal by construction (the
  momentum is conserved to the integrator's accuracy, tested to 1e-10), and
  because it reports the holding force a gripper must bear; its price is a
  stiffness that sets the step (``h`` well below ``1/omega``).

All of it is integrated by one classical RK4 over a state in momentum
coordinates: the robot's q, its momentum (linear, angular about the world
origin; the base's velocity solved from it and the joint rates by
``Robot.base_velocity``) and joint rates (``qdd`` from the ABA); the target's
centre of mass, linear momentum, angular momentum about the world origin and
quaternion.  The total momentum is then linear in the state and its rate
zero at every stage, so RK4 keeps it to round-off (measured 4e-15 relative
through contact and hold, by ``Robot.momentum`` from q, v); in q, v
coordinates the same run drifted 1e-9 (a nonlinear invariant across the
contact's stiff transients).  Quaternions are renormalised after each stage
and step.

Outcome (:class:`GraspRun`): ``"held"``, or the failure with its reason:
``"missed"`` (never closed), ``"pushed away"`` (the fixture moved off beyond
``push_distance`` from the gripper before closure), ``"force limit"`` (contact
or hold force above the gripper's ``force_limit``), ``"joint limit"`` (a joint
outside its URDF limits).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from spacearm.fields import Field
from spacearm.mission.contact import (
    BODY,
    BODY_SIZE,
    S_C,
    S_H,
    S_P,
    S_Q,
    SPHERE,
    STATE_SIZE,
    TORQUE,
    W_F,
    W_R,
    WORK_SIZE,
    ContactLaw,
    contact_forces,
    shape_row,
)
from spacearm.mission.target import Fixture, Target
from spacearm.validation import SpacearmError

OUTCOMES = ("held", "missed", "pushed away", "force limit", "joint limit")


@dataclass(frozen=True)
class Gripper:
    """A two-jaw gripper around a bar, in the gripper link's frame (x the
    approach axis, z along the bar; the bar's centre at the origin when
    grasped).

    ``opening`` [m]: the free gap each side of the bar when open;
    ``finger_length`` [m] in front of the bar's centre; ``pad_radius`` [m];
    ``palm_gap`` [m] behind the bar; ``capture_tolerance`` [m], ``capture_speed``
    [m/s] the closure condition; ``force_limit`` [N]; ``push_distance`` [m];
    the hold's ``stiffness`` [N/m], ``damping`` [N s/m], ``rot_stiffness``
    [N m/rad], ``rot_damping`` [N m s/rad].
    """

    link: str = "end_effector"
    opening: float = 0.03
    finger_length: float = 0.08
    pad_radius: float = 0.01
    palm_gap: float = 0.01
    capture_tolerance: float = 0.02
    capture_speed: float = 0.05
    force_limit: float = 500.0
    push_distance: float = 0.15
    stiffness: float = 2e4
    damping: float = 400.0
    rot_stiffness: float = 100.0
    rot_damping: float = 1.0

    def spheres(self, fixture: Fixture) -> np.ndarray:
        """The contact spheres (k, 4): centre in the link frame and radius."""
        r, rp = fixture.radius, self.pad_radius
        half = 0.25 * fixture.length
        rows = [(-(r + rp + self.palm_gap), 0.0, z) for z in (-half, 0.0, half)]
        y = r + rp + self.opening
        for side in (-1.0, 1.0):
            for x in np.linspace(-r, self.finger_length, 4):
                for z in (-half, half):
                    rows.append((float(x), side * y, z))
        return np.array([SPHERE.pack(0, centre=c, radius=rp) for c in rows])


GRIPPER_FIELDS: dict[str, Field] = {
    "link": Field("str", "end_effector", doc="the gripper link"),
    "opening": Field("float", 0.03, lo=0.0, hi=1.0, doc="free gap each side of the bar [m]"),
    "finger_length": Field("float", 0.08, lo=0.0, hi=1.0, doc="jaws in front of the bar [m]"),
    "pad_radius": Field("float", 0.01, lo=0.0, lo_open=True, hi=0.2, doc="[m]"),
    "palm_gap": Field("float", 0.01, lo=0.0, hi=1.0, doc="palm behind the bar [m]"),
    "capture_tolerance": Field("float", 0.02, lo=0.0, lo_open=True, hi=1.0,
                               doc="closure: the bar's centre this near the origin [m]"),
    "capture_speed": Field("float", 0.05, lo=0.0, lo_open=True, hi=10.0,
                           doc="closure: relative speed below [m/s]"),
    "force_limit": Field("float", 500.0, lo=0.0, lo_open=True, hi=1e7, doc="[N]"),
    "push_distance": Field("float", 0.15, lo=0.0, lo_open=True, hi=10.0,
                           doc="the fixture this far off after a touch: pushed away [m]"),
    "stiffness": Field("float", 2e4, lo=0.0, lo_open=True, hi=1e9, doc="hold [N/m]"),
    "damping": Field("float", 400.0, lo=0.0, hi=1e7, doc="hold [N s/m]"),
    "rot_stiffness": Field("float", 100.0, lo=0.0, lo_open=True, hi=1e8, doc="hold [N m/rad]"),
    "rot_damping": Field("float", 1.0, lo=0.0, hi=1e6, doc="hold [N m s/rad]"),
}


def gripper_from_table(table: dict, source: str = "<scenario>") -> Gripper:
    """A :class:`Gripper` from a ``[gripper]`` table (one-line errors naming
    the key)."""
    from spacearm.scenarios.schema import validate

    return Gripper(**validate({"gripper": table}, {"gripper": GRIPPER_FIELDS},
                              source)["gripper"])


class GraspRun(NamedTuple):
    """A grasp's history: t (m,), the robot's q, v (m, nq), (m, nv), the
    target's states (m, STATE_SIZE), the contact's total normal force and the
    hold's force norm (m,) [N], the momentum (m, 6) (linear, angular about the
    world origin) of servicer, arm and target, the outcome and its time."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    target: np.ndarray
    contact_force: np.ndarray
    hold_force: np.ndarray
    momentum: np.ndarray
    outcome: str
    t_outcome: float
    t_closure: float

    @property
    def success(self) -> bool:
        return self.outcome == "held"


def _unit(q: np.ndarray) -> np.ndarray:
    """The free base's quaternion q[3:7] renormalised (a copy)."""
    out = q.copy()
    out[3:7] /= np.linalg.norm(out[3:7])
    return out


def target_state(target: Target, com, velocity, quat, rate) -> np.ndarray:
    """The contact module's free-body state of the target."""
    R = Rotation.from_quat(quat)
    st = np.zeros(STATE_SIZE)
    st[S_C:S_C + 3] = com
    st[S_P:S_P + 3] = target.mass * np.asarray(velocity, float)
    st[S_H:S_H + 3] = R.apply(target.inertia @ np.asarray(rate, float))
    st[S_Q:S_Q + 4] = quat
    return st


def system_momentum(robot, q, v, target: Target, st) -> np.ndarray:
    """Linear and angular (about the world origin) momentum of the robot and
    the target, (6,)."""
    lin, ang = robot.momentum(q, v)
    p = st[S_P:S_P + 3]
    c = st[S_C:S_C + 3]
    return np.concatenate([lin + p, ang + np.cross(c, p) + st[S_H:S_H + 3]])


def fly_grasp(robot, q, v, target: Target, st, fixture: Fixture, law: ContactLaw,
              gripper: Gripper, control: Callable, t0: float, duration: float,
              h: float = 5e-4, stop_on_outcome: bool = False,
              after_closure: Callable | None = None) -> GraspRun:
    """Integrate the robot and the target through contact and hold.

    ``q, v``: the robot's state at ``t0``; ``st``: the target's
    (:func:`target_state`); ``control(t, q, v) -> tau`` (n_joints,) the joint
    torques, held over a step.  Runs ``duration`` [s] with step ``h``; with
    ``stop_on_outcome`` it stops at a failure.  ``after_closure(t, q, v, t_c, s)``,
    if given, replaces ``control`` from the step after the jaws close
    (``t_c`` the closure time, ``s`` the target's state, its centre of mass
    and quaternion as in ``st``): the hold's, e.g. the detumbling controller.
    """
    if robot.base != "free":
        raise SpacearmError(f"robot: a 3-D grasp needs a free base, this robot's is "
                            f"{robot.base}")
    nq, nv = robot.nq, robot.nv
    qdot = robot.base_type.qdot
    nqb, nb = robot.base_type.nq, robot.n_base
    spheres = gripper.spheres(fixture)
    shape = shape_row(fixture, target.com)
    c = law.vector()
    body = np.zeros((2, BODY_SIZE))
    body[0] = BODY.pack(0, mass=1.0, inertia_inv=np.eye(3).reshape(9))
    body[1] = BODY.pack(0, mass=target.mass, inertia_inv=target.inertia_inv.reshape(9))
    S = np.zeros((2, STATE_SIZE))
    W = np.zeros((2, WORK_SIZE))
    Iinv = target.inertia_inv
    lo, hi = robot.tree.lower, robot.tree.upper
    fix_pos = fixture.position - target.com
    hold = {"on": False, "rel_p": None, "rel_R": None}

    def spin(s):
        """The target's spin about its com from its momentum about the origin."""
        return s[S_H:S_H + 3] - np.cross(s[S_C:S_C + 3], s[S_P:S_P + 3])

    def wrench(qq, vv, s):
        """(the wrench on the gripper (force, torque about its origin, world),
        its origin, force and torque on the target about its com, the normal
        force, the hold's force norm)."""
        T = robot.frame_pose(qq, gripper.link)
        J = robot.jacobian(qq, gripper.link)
        tw = J @ vv
        Rt = Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
        ct = s[S_C:S_C + 3]
        wt = Rt @ (Iinv @ (Rt.T @ spin(s)))
        if not hold["on"]:
            S[0, S_C:S_C + 3] = T[:3, 3]
            S[0, S_P:S_P + 3] = tw[:3]
            S[0, S_H:S_H + 3] = tw[3:]
            W[0, W_R:W_R + 9] = T[:3, :3].reshape(9)
            S[1] = s
            S[1, S_H:S_H + 3] = spin(s)
            W[1, W_R:W_R + 9] = Rt.reshape(9)
            fn, _ = contact_forces(c, body, spheres, shape, S, W, 0, 1)
            fa = W[0, W_F:W_F + 6].copy()
            ft = W[1, W_F:W_F + 3].copy()
            tt = W[1, W_F + TORQUE:W_F + TORQUE + 3].copy()
            return J, fa, T[:3, 3], ft, tt, fn, 0.0, wt
        # the hold: a spring-damper from the gripper's frame to the frame it
        # had on the fixture at closure, force at the gripper's origin
        pg, Rg = T[:3, 3], T[:3, :3]
        p_goal = ct + Rt @ hold["rel_p"]
        R_goal = Rt @ hold["rel_R"]
        v_goal = s[S_P:S_P + 3] / target.mass + np.cross(wt, pg - ct)
        f = gripper.stiffness * (p_goal - pg) + gripper.damping * (v_goal - tw[:3])
        rot = Rotation.from_matrix(R_goal @ Rg.T).as_rotvec()
        m = gripper.rot_stiffness * rot + gripper.rot_damping * (wt - tw[3:])
        fa = np.concatenate([f, m])
        return (J, fa, pg, -f, -m - np.cross(pg - ct, f), 0.0, float(np.linalg.norm(f)), wt)

    def velocity(qq, y):
        return np.concatenate([robot.base_velocity(qq, y[6:], y[:6]), y[6:]])

    def rates(qq, y, s, tau):
        """The state's rates: the robot's q, its momentum (world, about the
        origin) and joint rates y = (h_r, qd); the target's com, momentum,
        angular momentum about the origin, quaternion."""
        vv = velocity(qq, y)
        J, fa, pg, ft, tt, fn, fh, wt = wrench(qq, vv, s)
        acc = robot.forward_dynamics(qq, vv, np.concatenate([np.zeros(nb), tau]) + J.T @ fa)
        dy = np.concatenate([fa[:3], np.cross(pg, fa[:3]) + fa[3:], acc[nb:]])
        x, yq, z, w = s[S_Q:S_Q + 4]
        dq = 0.5 * np.array([w * wt[0] + wt[1] * z - wt[2] * yq,     # q' = 1/2 (w, 0) q
                             w * wt[1] + wt[2] * x - wt[0] * z,
                             w * wt[2] + wt[0] * yq - wt[1] * x,
                             -x * wt[0] - yq * wt[1] - z * wt[2]])
        ds = np.zeros(STATE_SIZE)
        ds[S_C:S_C + 3] = s[S_P:S_P + 3] / target.mass
        ds[S_P:S_P + 3] = ft
        ds[S_H:S_H + 3] = np.cross(s[S_C:S_C + 3], ft) + tt
        ds[S_Q:S_Q + 4] = dq
        return np.concatenate([qdot(qq[:nqb], vv[:nb]), vv[nb:]]), dy, ds, fn, fh

    n = max(1, int(round(duration / h)))
    ts = t0 + h * np.arange(n + 1)
    Q = np.empty((n + 1, nq))
    V = np.empty((n + 1, nv))
    ST = np.empty((n + 1, STATE_SIZE))
    FN = np.zeros(n + 1)
    FH = np.zeros(n + 1)
    P = np.empty((n + 1, 6))
    q, v, s = np.array(q, float), np.array(v, float), np.array(st, float)
    lin, ang = robot.momentum(q, v)
    y = np.concatenate([lin, ang, v[nb:]])
    s[S_H:S_H + 3] += np.cross(s[S_C:S_C + 3], s[S_P:S_P + 3])   # about the origin
    Q[0], V[0], ST[0] = q, v, st
    P[0] = system_momentum(robot, q, v, target, st)
    outcome, t_out, t_close = "missed", math.nan, math.nan
    touched = False
    last = n
    for k in range(n):
        if hold["on"] and after_closure is not None:
            tau = np.asarray(after_closure(ts[k], q, v, t_close, s), float)
        else:
            tau = np.asarray(control(ts[k], q, v), float)
        dq1, a1, d1, fn, fh = rates(q, y, s, tau)
        FN[k], FH[k] = fn, fh
        dq2, a2, d2, _, _ = rates(_unit(q + 0.5 * h * dq1), y + 0.5 * h * a1, s + 0.5 * h * d1,
                                  tau)
        dq3, a3, d3, _, _ = rates(_unit(q + 0.5 * h * dq2), y + 0.5 * h * a2, s + 0.5 * h * d2,
                                  tau)
        dq4, a4, d4, _, _ = rates(_unit(q + h * dq3), y + h * a3, s + h * d3, tau)
        q = _unit(q + (h / 6.0) * (dq1 + 2 * dq2 + 2 * dq3 + dq4))
        y = y + (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4)
        s = s + (h / 6.0) * (d1 + 2 * d2 + 2 * d3 + d4)
        s[S_Q:S_Q + 4] /= np.linalg.norm(s[S_Q:S_Q + 4])
        v = velocity(q, y)
        sc = s.copy()
        sc[S_H:S_H + 3] = spin(s)
        Q[k + 1], V[k + 1], ST[k + 1] = q, v, sc
        P[k + 1] = system_momentum(robot, q, v, target, sc)
        touched |= fn > 0.0
        # -- closure, failures --
        T = robot.frame_pose(q, gripper.link)
        Rt = Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
        ct = s[S_C:S_C + 3]
        bar = ct + Rt @ fix_pos
        local = T[:3, :3].T @ (bar - T[:3, 3])          # the bar's centre, gripper frame
        failure = None
        if max(fn, fh) > gripper.force_limit:
            failure = "force limit"
        elif np.any(Q[k + 1, nqb:] < lo) or np.any(Q[k + 1, nqb:] > hi):
            failure = "joint limit"
        elif not hold["on"] and touched and np.linalg.norm(local) > gripper.push_distance:
            failure = "pushed away"
        if failure is not None and outcome in ("missed", "held"):
            outcome, t_out = failure, float(ts[k + 1])
            if stop_on_outcome:
                last = k + 1
                break
        if not hold["on"] and outcome == "missed" \
                and math.hypot(local[0], local[1]) < gripper.capture_tolerance \
                and abs(local[2]) < 0.5 * fixture.length:
            J = robot.jacobian(q, gripper.link)
            tw = J @ v
            wt = Rt @ (Iinv @ (Rt.T @ spin(s)))
            vrel = s[S_P:S_P + 3] / target.mass + np.cross(wt, T[:3, 3] - ct) - tw[:3]
            if np.linalg.norm(vrel) < gripper.capture_speed:
                hold.update(on=True, rel_p=Rt.T @ (T[:3, 3] - ct), rel_R=Rt.T @ T[:3, :3])
                outcome, t_out, t_close = "held", float(ts[k + 1]), float(ts[k + 1])
    sl = slice(0, last + 1)
    return GraspRun(ts[sl], Q[sl], V[sl], ST[sl], FN[sl], FH[sl], P[sl], outcome, t_out,
                    t_close)
