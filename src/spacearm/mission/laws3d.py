"""The controllers of the 3-D capture after closure: the registered laws.

``spacearm mission capture-3d --controller ctc,smc,nsmctc,impedance`` flies
the capture once per law; without ``--controller`` it flies the scenario's
own ``[detumble]`` joint damping (:data:`DEFAULT`, unchanged).  Each law is
the registered controller's compiled step (:class:`ControllerSample`), on
the servicer's joints, with internal torques only (no thrusters):

* **ctc, smc, nsmctc, pd** (joint space): from the lock on, the detumble and
  stabilise: the set-point is the joint posture at the lock (rates zero),
  the gains fitted to the robot carrying the target
  (:func:`spacearm.controllers.defaults.controller`, the rule every law's
  defaults follow, at the locked robot's H*), the control period the locked
  phase's step ``[detumble] step``.  The controllers' model is that locked
  robot (the target's mass properties known once it is caught, as the
  damping's own H* does); its H*, C* are those at zero momentum, so the
  momentum the target brought is a model error the laws must reject.  From
  closure to the lock (``[detumble] lock_after``) the hold is the damping's.
* **impedance** (the compliant capture): from closure on, a Cartesian
  impedance of the gripper about its pose at closure (relative to the
  servicer's base), a 6-D spring-damper between servicer and target through
  the arm (:func:`impedance_gains`); after the lock the same law and
  set-point with the gains of the robot carrying the target.

The approach is the same for every law (the plan's torque and its joint PD):
a law changes what happens once the jaws have closed.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from spacearm.models import spatial as sp
from spacearm.simulation.once import ControllerSample
from spacearm.validation import SpacearmError

DEFAULT = "damping"          # the [detumble] joint damping: what runs without --controller
JOINT_LAWS = ("ctc", "smc", "nsmctc", "pd")
LAWS = (*JOINT_LAWS, "impedance")
IMPEDANCE_WN = 3.0           # [rad/s] the spring-damper's bandwidth on the apparent inertia
IMPEDANCE_ZETA = 1.0         # its damping ratio
STEP_SHARE = 0.5             # a damping c on inertia m moved by the step h: c h / m at most
SUBSTEPS = 4                 # RK4 steps per control period of a registered law in the locked
#                              phase (its torque held over [detumble] step; the plant at a
#                              quarter of it, so that the momentum holds to 1e-10 under
#                              the switching laws)


def check_law(name: str) -> str:
    if name not in LAWS:
        raise SpacearmError(f"--controller: expected one of {', '.join(LAWS)} for a "
                            f"capture-3d scenario, got {name!r}")
    return name


def carrying(sc, q, s):
    """The servicer carrying the target rigidly on its gripper link as it is at
    the full configuration ``q`` and target state ``s`` (the lock's robot)."""
    from spacearm.mission.contact import S_C, S_Q

    robot, tgt = sc.robot, sc.target
    T = robot.frame_pose(q, sc.gripper.link)
    Rg, pg = T[:3, :3], T[:3, 3]
    R = Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
    R_local = Rg.T @ R
    return robot.with_payload(sc.gripper.link, tgt.mass, Rg.T @ (s[S_C:S_C + 3] - pg),
                              R_local @ tgt.inertia @ R_local.T)


def impedance_gains(sc, robot, q, h: float, held=None) -> dict:
    """The impedance's gains on ``robot`` (the servicer, or the servicer
    carrying the target) at the full configuration ``q``, for the step ``h``;
    ``held``: the robot carrying the target, whose inertia the gains are
    designed on (default ``robot``):

    * per Cartesian axis, a critically damped spring-damper at
      :data:`IMPEDANCE_WN` on the apparent inertia at the gripper,
      ``Lambda = (J H*^-1 J^T)^-1`` (J the gripper's Jacobian relative to the
      base, H* the generalized inertia of the servicer carrying the target):
      ``K_i = Lambda_ii wn^2``, ``D_i = 2 zeta Lambda_ii wn``;
    * each damping at most ``STEP_SHARE`` times the gripper link's mass (its
      smallest principal inertia) of ``robot`` over h: through the compliant
      hold the light gripper link is what the damping moves fastest, and the
      sampled damping ``c h / m`` must stay below 1 (after the lock that link
      carries the target, and the bound no longer binds);
    * a joint damping ``[detumble] kd H*_jj`` on the self-motion, each at
      most ``STEP_SHARE H*_jj / h`` (H* of ``robot``).
    """
    from spacearm.controllers import Impedance

    held = robot if held is None else held
    wn, z = IMPEDANCE_WN, IMPEDANCE_ZETA
    n = robot.n_joints
    _, _, J = Impedance(held, link=sc.gripper.link).pose(q[robot.nq - n:])
    Hs = held.generalized_inertia(q)
    lam = np.diag(np.linalg.inv(J @ np.linalg.solve(Hs, J.T)))
    k = sc.robot.link_names.index(sc.gripper.link)
    body = robot.tree.body[int(robot.tree.link_body[k])]
    mg = float(body[sp.B_MASS])
    ig = float(np.linalg.eigvalsh(body[sp.B_ICOM:sp.B_ICOM + 9].reshape(3, 3)).min())
    cap = np.array([STEP_SHARE * mg / h] * 3 + [STEP_SHARE * ig / h] * 3)
    Hd = np.diag(robot.generalized_inertia(q))
    dq = np.minimum(sc.detumble["kd"] * Hd, STEP_SHARE * Hd / h)
    r6 = lambda v: tuple(float(f"{x:.6g}") for x in v)  # noqa: E731
    return {"stiffness": r6(lam * wn ** 2), "damping": r6(np.minimum(2 * z * lam * wn, cap)),
            "joint_damping": r6(dq)}


def impedance_law(sc, robot, q, target: tuple, h: float, held=None) -> ControllerSample:
    """The impedance controller on ``robot`` about ``target`` (the gripper's
    pose at closure, base frame: position and rotation vector), its gains
    designed on ``held`` (:func:`impedance_gains`)."""
    from spacearm.controllers import Impedance

    ctrl = Impedance(robot, sample_time=h, link=sc.gripper.link, target=target,
                     **impedance_gains(sc, robot, q, h, held))
    return ControllerSample(ctrl)


def gripper_target(sc, q) -> tuple:
    """The gripper's pose relative to the servicer's base at joints of the full
    configuration ``q``: (position, rotation vector)."""
    from spacearm.controllers import Impedance

    R, p, _ = Impedance(sc.robot, link=sc.gripper.link).pose(q[sc.robot.nq - sc.robot.n_joints:])
    return (*p.tolist(), *Rotation.from_matrix(R).as_rotvec().tolist())


def joint_law(name: str, locked, q, duration: float, h: float) -> ControllerSample:
    """Joint law ``name`` with gains fitted to the locked robot at the lock's
    posture (full configuration ``q``), control period ``h``."""
    from spacearm.controllers import defaults
    from spacearm.trajectories import SetPoint

    n = locked.n_joints
    qj = np.asarray(q[locked.nq - n:], float)
    ctrl = defaults.controller(name, locked, SetPoint(q=tuple(qj)), duration, sample_time=h,
                               q0=qj)
    return ControllerSample(ctrl)


def gains_of(law: ControllerSample) -> dict:
    """The controller's gains, for the report (every dataclass field but the
    model, as plain numbers)."""
    import dataclasses

    c = law.controller
    out = {}
    for f in dataclasses.fields(c):
        if f.name == "model":
            continue
        v = getattr(c, f.name)
        if isinstance(v, tuple):
            v = [float(x) for x in v]
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            v = float(v) if math.isfinite(float(v)) else None
        out[f.name] = v
    return out


__all__ = ["DEFAULT", "JOINT_LAWS", "LAWS", "carrying", "check_law", "gains_of",
           "gripper_target", "impedance_gains", "impedance_law", "joint_law"]
