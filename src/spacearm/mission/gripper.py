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
and step.  The step is compiled (:func:`spacearm.mission.grasp_kernel.grasp_step`,
shared with the Gymnasium environment ``spacearm/Capture3D-v0``); the
controller ``control`` is called from Python once per step.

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
    S_C,
    S_H,
    S_P,
    S_Q,
    SPHERE,
    STATE_SIZE,
    ContactLaw,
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
    from spacearm.mission import grasp_kernel as gk

    nq, nv = robot.nq, robot.nv
    nb = robot.n_base
    model, contact = gk.pack(robot, target, fixture, law, gripper)
    work = gk.make_work(robot.tree.topo.shape[0], nq, nv)
    hold = gk.HOLD.pack(0, armed=1.0)
    report = np.zeros(gk.REPORT_SIZE)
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
    last = n
    state = (q, y, s, v)
    for k in range(n):
        if hold[gk.H_ON] and after_closure is not None:
            tau = after_closure(ts[k], q.copy(), v.copy(), t_close, s.copy())
        else:
            tau = control(ts[k], q.copy(), v.copy())
        tau = np.ascontiguousarray(tau, dtype=float)
        gk.grasp_step(model, contact, hold, state, tau, h, work, report)
        FN[k], FH[k] = report[gk.R_FN], report[gk.R_FH]
        Q[k + 1], V[k + 1], ST[k + 1] = q, v, s
        ST[k + 1, S_H:S_H + 3] = report[gk.R_SPIN:gk.R_SPIN + 3]
        P[k + 1] = report[gk.R_MOM:gk.R_MOM + 6]
        fail = int(report[gk.R_FAIL])
        if fail and outcome in ("missed", "held"):
            outcome, t_out = OUTCOMES[fail], float(ts[k + 1])
            if stop_on_outcome:
                last = k + 1
                break
        if report[gk.R_CLOSED]:
            outcome, t_out, t_close = "held", float(ts[k + 1]), float(ts[k + 1])
    sl = slice(0, last + 1)
    return GraspRun(ts[sl], Q[sl], V[sl], ST[sl], FN[sl], FH[sl], P[sl], outcome, t_out,
                    t_close)
