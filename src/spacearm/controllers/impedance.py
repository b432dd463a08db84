"""Cartesian impedance control of a frame (a gripper), without inertia shaping.

The frame's pose ``x = (p, R)`` (:mod:`spacearm.models.chain`, in the base
frame) and its geometric Jacobian ``J(q)`` (6, n) come from the controller's
model; the law makes the frame behave as a 6-D spring-damper about its
set-point ``x_d``:

``tau = M(q) qdd_d + C(q, qd) qd_d + G(q) + J(q)^T (K e + D e') - D_q (qd - qd_d)``

* ``e = (p_d - p, e_o)``, the orientation error ``e_o = 1/2 sum_i r_i x
  r_d,i`` (r_i the columns of R; Siciliano et al., eq. 3.85: ``sin(angle)``
  times the axis, exact to first order);
* ``e' = J(q_d) qd_d - J(q) qd`` (the set-point's twist minus the frame's);
* ``K = diag(stiffness)`` [N/m, N m/rad], ``D = diag(damping)`` [N s/m, N m
  s/rad], both in base-frame axes, and ``D_q`` a joint damping [N m s/rad]
  for the motions J does not see (a redundant arm's self-motion);
* the set-point follows the joint reference ``x_d = x(q_d)`` (so the law
  tracks any joint trajectory, as the other laws do), or is fixed by
  ``target`` (position and rotation vector in the base frame); with a fixed
  target the model term is ``G(q)`` alone (``qd_d = qdd_d = 0``).

**The stiffness it promises.**  At rest under an external wrench ``F`` at the
point, ``J^T (K e + F) = 0``: for a Jacobian of full row rank, ``K (x - x_d)
= F`` (the translational part exactly, the rotational one to ``sin`` of the
angle), whatever the arm's inertia and redundancy.  With a fixed target
``V = 1/2 qd^T M qd + 1/2 e_p^T K_p e_p + ...`` decreases by ``e'^T D e' +
qd^T D_q qd``: the set-point is reached (Takegaki and Arimoto's argument).
Checked in ``tests/test_impedance.py`` against the analytic statics.

On a floating base the model is Umetani and Yoshida's H*, C* (no gravity):
the law acts on the frame's pose relative to the base, with internal torques
only, so it keeps the system's momentum (the compliant capture of
:mod:`spacearm.mission.capture3d` uses it after closure).

References
----------
Hogan, N. (1985). Impedance control: an approach to manipulation. ASME J.
Dyn. Syst. Meas. Control 107.
Takegaki, M., Arimoto, S. (1981). A new feedback method for dynamic control
of manipulators. ASME J. Dyn. Syst. Meas. Control 103.
Siciliano, B. et al. (2009). Robotics: Modelling, Planning and Control.
Springer. (Section 3.7.3, the orientation error.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from spacearm._jit import jit
from spacearm.controllers.base import GAIN_MAX, Controller, gains, logged
from spacearm.fields import Field
from spacearm.layout import ANG, LIN, MAT3, VEC3, VEC6, XX, YX, ZX, Layout, X, Y, Z
from spacearm.models import chain as ch
from spacearm.models.backends import model_torque
from spacearm.validation import SpacearmError

PARAMS = Layout("impedance", head=(("stiffness", VEC6), ("damping", VEC6), ("fixed", 1),
                                   ("target_pos", VEC3), ("target_rot", MAT3)),
                joint=("joint_damping",))
P_HEAD, P_K, P_D, P_FIXED, P_TPOS, P_TROT, P_DQ = PARAMS.constants()
P_CHAIN = len(PARAMS.joint)   # the packed chain (models.chain.CHAIN) follows the blocks
IMP_LOG = logged("impedance",
                 s=("N m", "the impedance torque J^T (K e + D e') on the joint"),
                 ep=("m", "|p_d - p|, the frame's position error (on every joint)"),
                 eo=("rad", "|e_o|, the frame's orientation error (on every joint)"))
L_HEAD, L_S, L_EP, L_EO = IMP_LOG.constants()
# the step's scratch: the wrench, two zero vectors, the two Jacobians and poses
WORK = Layout("impedance work", head=(("wrench", VEC6), ("twist", VEC6)),
              joint=("zero", "zero2"), arrays=(("j", VEC6), ("jd", VEC6)))
W_HEAD, W_WRENCH, W_TWIST, W_ZERO, W_ZERO2, W_J, W_JD = WORK.constants()


@jit(inline="always")
def _cross_half_sum(pose, at, pd, dat):
    """1/2 sum_i r_i x r_d,i of the rotations pose[at:at+9], pd[dat:dat+9]
    (row major: column i is (M[XX + i], M[YX + i], M[ZX + i]))."""
    ex = 0.0
    ey = 0.0
    ez = 0.0
    for i in range(VEC3):
        ax, ay, az = pose[at + XX + i], pose[at + YX + i], pose[at + ZX + i]
        bx, by, bz = pd[dat + XX + i], pd[dat + YX + i], pd[dat + ZX + i]
        ex += ay * bz - az * by
        ey += az * bx - ax * bz
        ez += ax * by - ay * bx
    return 0.5 * ex, 0.5 * ey, 0.5 * ez


@jit(inline="always")
def impedance_step(c, model, t, y, r, tau):
    n = tau.shape[0]
    cp, cw, log = c.params, c.work, c.log
    chain = cp[P_HEAD + P_CHAIN * n:]
    ps = ch.pose_size(n)
    ws = W_HEAD + (W_JD + VEC6) * n   # WORK.size(n): the poses follow
    pose = cw[ws:ws + ps]
    pose_d = cw[ws + ps:ws + 2 * ps]
    J = cw[W_HEAD + W_J * n:W_HEAD + (W_J + VEC6) * n].reshape((VEC6, n))
    Jd = cw[W_HEAD + W_JD * n:W_HEAD + (W_JD + VEC6) * n].reshape((VEC6, n))
    zero = cw[W_HEAD + W_ZERO * n:W_HEAD + (W_ZERO + 1) * n]
    zero2 = cw[W_HEAD + W_ZERO2 * n:W_HEAD + (W_ZERO2 + 1) * n]
    wrench = cw[W_WRENCH:W_WRENCH + VEC6]
    twist = cw[W_TWIST:W_TWIST + VEC6]
    q = y[0:n]
    qd = y[n:2 * n]
    fixed = cp[P_FIXED] > 0.0
    ch.chain_kinematics(chain, q, pose, J)
    for k in range(VEC6):
        s = 0.0
        for j in range(n):
            s += J[k, j] * qd[j]
        twist[k] = -s                       # e' = twist_d - J qd
    if fixed:
        tx, ty, tz = cp[P_TPOS + X], cp[P_TPOS + Y], cp[P_TPOS + Z]
        eox, eoy, eoz = _cross_half_sum(pose, ch.PO_ROT, cp, P_TROT)
    else:   # the set-point rides on the joint reference: x_d = x(q_d)
        ch.chain_kinematics(chain, r[0:n], pose_d, Jd)
        for k in range(VEC6):
            s = 0.0
            for j in range(n):
                s += Jd[k, j] * r[n + j]
            twist[k] += s
        tx = pose_d[ch.PO_POINT + X]
        ty = pose_d[ch.PO_POINT + Y]
        tz = pose_d[ch.PO_POINT + Z]
        eox, eoy, eoz = _cross_half_sum(pose, ch.PO_ROT, pose_d, ch.PO_ROT)
    epx = tx - pose[ch.PO_POINT + X]
    epy = ty - pose[ch.PO_POINT + Y]
    epz = tz - pose[ch.PO_POINT + Z]
    wrench[LIN + X] = epx
    wrench[LIN + Y] = epy
    wrench[LIN + Z] = epz
    wrench[ANG + X] = eox
    wrench[ANG + Y] = eoy
    wrench[ANG + Z] = eoz
    for k in range(VEC6):   # K e + D e'
        wrench[k] = cp[P_K + k] * wrench[k] + cp[P_D + k] * twist[k]
    # the model term: M qdd_d + C qd_d + G (reference) or G (fixed target)
    for j in range(n):
        zero[j] = 0.0
        zero2[j] = 0.0
    if fixed:
        model_torque(model, q, qd, zero, zero2, tau)
    else:
        model_torque(model, q, qd, r[2 * n:3 * n], r[n:2 * n], tau)
    ep = math.sqrt(epx * epx + epy * epy + epz * epz)
    eo = math.sqrt(eox * eox + eoy * eoy + eoz * eoz)
    for j in range(n):
        s = 0.0
        for k in range(VEC6):
            s += J[k, j] * wrench[k]
        rate = qd[j] if fixed else qd[j] - r[n + j]
        tau[j] += s - cp[P_HEAD + P_DQ * n + j] * rate
        log[L_HEAD + L_S * n + j] = s
        log[L_HEAD + L_EP * n + j] = ep
        log[L_HEAD + L_EO * n + j] = eo


def _six(name: str, value) -> tuple[float, ...]:
    """Six gains (three translational, three rotational), >= 0, finite."""
    ok = not isinstance(value, (str, bytes)) and np.ndim(value) == 1 and len(value) == 6
    try:
        v = np.asarray(value, dtype=float) if ok else None
    except (TypeError, ValueError):
        v = None
    if v is None or not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > GAIN_MAX):
        raise SpacearmError(f"{name}: expected 6 numbers in [0, {GAIN_MAX:g}] (x, y, z, then "
                            f"about x, y, z), got {value!r}")
    return tuple(float(x) for x in v)


def _floats(name: str, value, size: int, what: str) -> tuple[float, ...]:
    ok = not isinstance(value, (str, bytes)) and np.ndim(value) == 1 and len(value) == size
    try:
        v = np.asarray(value, dtype=float) if ok else None
    except (TypeError, ValueError):
        v = None
    if v is None or not np.all(np.isfinite(v)):
        raise SpacearmError(f"{name}: expected {size} finite numbers ({what}), got {value!r}")
    return tuple(float(x) for x in v)


def rotvec_matrix(rv) -> np.ndarray:
    """The rotation matrix of a rotation vector (axis times angle) [rad]."""
    rv = np.asarray(rv, float)
    th = float(np.linalg.norm(rv))
    if th == 0.0:
        return np.eye(3)
    a = rv / th
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * K @ K


@dataclass(frozen=True)
class Impedance(Controller):
    """Cartesian impedance control of a frame (see the module's docstring).

    Parameters
    ----------
    stiffness : 6 floats
        K along x, y, z [N/m] and about x, y, z [N m/rad], base-frame axes.
    damping : 6 floats
        D [N s/m], [N m s/rad].
    joint_damping : float or one per joint
        D_q [N m s/rad] on the joint rate error (self-motion of a redundant arm).
    link : str, optional
        The frame's link (default: the model's last link).
    point : 3 floats
        The controlled point in the link's frame [m].
    target : 6 floats, optional
        A fixed set-point: position [m] and rotation vector [rad] of the frame
        in the base frame; default: the frame's pose at the joint reference.
    """

    stiffness: tuple[float, ...] = (1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0)
    damping: tuple[float, ...] = (100.0, 100.0, 100.0, 10.0, 10.0, 10.0)
    joint_damping: float | tuple[float, ...] = 0.0
    link: str | None = None
    point: tuple[float, ...] = (0.0, 0.0, 0.0)
    target: tuple[float, ...] | None = None

    step = impedance_step
    LOG = IMP_LOG
    JOINT_FIELDS = ("joint_damping",)
    # the scenario tables' schema of the fields the generic reading would miss
    SCHEMA: ClassVar[dict] = {
        "link": Field("str", doc="the frame's link (default: the model's last link)"),
        "target": Field("floats", size=6, doc="fixed set-point: position [m], rotation "
                                              "vector [rad], base frame"),
    }

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", _six("stiffness", self.stiffness))
        object.__setattr__(self, "damping", _six("damping", self.damping))
        object.__setattr__(self, "joint_damping", gains("joint_damping", self.joint_damping))
        if self.link is not None and not isinstance(self.link, str):
            raise SpacearmError(f"link: expected a link name, got {self.link!r}")
        object.__setattr__(self, "point", _floats("point", self.point, 3,
                                                  "the point in the link's frame [m]"))
        if self.target is not None:
            object.__setattr__(self, "target", _floats(
                "target", self.target, 6, "position [m] and rotation vector [rad]"))
        super().__post_init__()
        self.chain()   # the link exists and is moved by a joint

    @property
    def frame(self) -> str:
        return self.link if self.link is not None else self.model.link_names[-1]

    def chain(self) -> np.ndarray:
        return ch.pack_chain(self.model, self.frame, self.point)

    def pose(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R, p, J) of the frame at joints ``q`` on the controller's model (base
        frame), by the compiled kinematics the step uses."""
        return ch.frame_kinematics(self.chain(), q)

    def work_size(self) -> int:
        n = self.n_joints
        return WORK.size(n) + 2 * ch.pose_size(n)

    def params_vector(self) -> np.ndarray:
        n = self.n_joints
        fixed = self.target is not None
        t = self.target if fixed else (0.0,) * 6
        head = PARAMS.pack(n, stiffness=self.stiffness, damping=self.damping,
                           fixed=1.0 if fixed else 0.0, target_pos=t[:3],
                           target_rot=rotvec_matrix(t[3:]).ravel(),
                           joint_damping=self.joint_damping)
        return np.concatenate([head, self.chain()])


# the scratch's size as the step computes it (WORK.size without a call)
assert WORK.size(7) == W_HEAD + (W_JD + VEC6) * 7
