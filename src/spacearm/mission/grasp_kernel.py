"""The compiled step of the 3-D grasp (numba): the robot on its free base
and the target, through contact and hold, one RK4 step at a time.

It is :func:`spacearm.mission.gripper.fly_grasp`'s integrator, the same
equations in the same coordinates (see that module's docstring): the
robot's q, its momentum (linear, angular about the world origin) and joint
rates; the target's centre of mass, linear momentum, angular momentum about
the world origin and quaternion; classical RK4 with the base quaternion
renormalised at every stage point and the target's after the step.  The
contact is :func:`spacearm.mission.contact.contact_forces`; the hold the
spring-damper on the relative pose and twist.  After each step,
:func:`grasp_step` also gives what the closure and failure checks read (the
bar's centre in the gripper frame, the relative velocity there), and sets
the hold once the jaws close.  One call is one step of one system, so that
the grasp (one system, a Python loop calling it) and the Gymnasium
environment ``spacearm/Capture3D-v0`` (a batch, :func:`batch_step`) share it.

Everything is packed by the layouts below; each compiled function takes at
most 8 parameters (bundles: :class:`GraspModel`, :class:`GraspContact`,
:class:`GraspWork`).
"""

from __future__ import annotations

import math
from functools import cache
from typing import NamedTuple

import numpy as np
from numba import prange

from spacearm._jit import jit, unique_cache_name, version
from spacearm.layout import (
    ANG,
    LIN,
    QW,
    QX,
    QY,
    QZ,
    VEC3,
    VEC6,
    XX,
    XY,
    XZ,
    YX,
    YY,
    YZ,
    ZX,
    ZY,
    ZZ,
    Layout,
    X,
    Y,
    Z,
)
from spacearm.mission.contact import (
    S_C,
    S_H,
    S_P,
    S_Q,
    STATE_SIZE,
    TORQUE,
    W_F,
    W_R,
    contact_forces,
)
from spacearm.models import spatial as sp
from spacearm.simulation import kernel

# the free base's coordinates and rates (Pinocchio's): q = (p, quat, joints),
# v = (v, w, joints) in the base frame
FREE_Q = Layout("free base coordinates", head=(("position", 3), ("quat", 4)))
NQB, FQ_P, FQ_Q = FREE_Q.constants()
NB = 6
# the robot's momentum coordinates: (linear, angular about the origin, joint rates)
MOMENTUM_Y = Layout("grasp momentum coordinates", head=(("linear", 3), ("angular", 3)))
NYB, MY_LIN, MY_ANG = MOMENTUM_Y.constants()
# the gripper's hold and the target's mass properties
GRIP = Layout("grasp gripper", head=(("stiffness", 1), ("damping", 1), ("rot_stiffness", 1),
                                     ("rot_damping", 1), ("mass", 1), ("inertia_inv", 9),
                                     ("fixture", 3), ("tolerance", 1), ("speed", 1),
                                     ("half_length", 1), ("force_limit", 1), ("push", 1)))
(GRIP_SIZE, G_K, G_D, G_KR, G_DR, G_MASS, G_IINV, G_FIX, G_TOL, G_SPEED, G_HALF,
 G_FMAX, G_PUSH) = GRIP.constants()
# the hold: on (1: the jaws hold), armed (1: they may close: no failure yet),
# touched (1: a contact force has acted), the gripper's frame in the target's
# body frame at closure
HOLD = Layout("grasp hold", head=(("on", 1), ("armed", 1), ("touched", 1), ("rel_p", 3),
                                  ("rel_r", 9)))
HOLD_SIZE, H_ON, H_ARMED, H_TOUCHED, H_P, H_R = HOLD.constants()
# the failures a step reports (gripper.OUTCOMES[code])
FAIL_NONE, FAIL_FORCE, FAIL_JOINT, FAIL_PUSHED = 0, 3, 4, 2
# what a step reports
REPORT = Layout("grasp step report", head=(("fn", 1), ("fh", 1), ("local", 3), ("vrel", 1),
                                           ("closed", 1), ("failure", 1), ("momentum", 6),
                                           ("spin", 3), ("vlocal", 3)))
(REPORT_SIZE, R_FN, R_FH, R_LOCAL, R_VREL, R_CLOSED, R_FAIL, R_MOM, R_SPIN,
 R_VLOCAL) = REPORT.constants()
# a step's scratch of 3- and 6-vectors and 3x3 rotations
STAGE = Layout("grasp stage scratch", head=(("tw", 6), ("fa", 6), ("ft", 3), ("tt", 3),
                                            ("wt", 3), ("pg", 3), ("rg", 9), ("rt", 9),
                                            ("hb", 6), ("root", 9), ("pb", 3), ("spin", 3),
                                            ("goal", 9), ("delta", 9)))
(STAGE_SIZE, K_TW, K_FA, K_FT, K_TT, K_WT, K_PG, K_RG, K_RT, K_HB, K_ROOT, K_PB,
 K_SPIN, K_GOAL, K_DELTA) = STAGE.constants()
RK4_A = (0.0, 0.5, 0.5, 1.0)   # the stage points' fractions of h
RK4_W = (1.0, 2.0, 2.0, 1.0)   # the stages' weights (times h / 6)
# the contact's two bodies (rows of GraspWork.S2, W2 and GraspContact.bodies)
GRIPPER_ROW, TARGET_ROW = 0, 1


class GraspModel(NamedTuple):
    """The robot for the compiled grasp: its tree (``topo``, ``body``),
    ``gravity`` (3,), the gripper link's body and pose in it, the root
    link's pose in the root body (4x4 each), and its joints' limits."""

    topo: np.ndarray
    body: np.ndarray
    gravity: np.ndarray
    grip_body: int
    grip_pose: np.ndarray
    root_pose: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class GraspContact(NamedTuple):
    """The contact law (``contact.LAW``), the two bodies (``contact.BODY``
    rows: the gripper link as a unit body, the target), the gripper's spheres,
    the fixture's shape (``contact.SHAPE``), the gripper and target
    (:data:`GRIP`)."""

    law: np.ndarray
    bodies: np.ndarray
    spheres: np.ndarray
    shape: np.ndarray
    grip: np.ndarray


class GraspWork(NamedTuple):
    """Preallocated scratch of one system (:func:`make_work`)."""

    W: np.ndarray        # the tree's workspace
    H: np.ndarray        # (nv, nv) mass matrix
    J: np.ndarray        # (6, nv) the gripper's Jacobian
    L: np.ndarray        # (6, 6) Cholesky factor
    tau: np.ndarray      # (nv,) generalized forces
    acc: np.ndarray      # (nv,) accelerations
    v: np.ndarray        # (nv,) the stage's velocity
    S2: np.ndarray       # (2, STATE) the contact's two bodies
    W2: np.ndarray       # (2, contact.WORK) their rotations and forces
    k: np.ndarray        # (STAGE_SIZE,)
    qs: np.ndarray       # (nq,) the stage point
    ys: np.ndarray       # (nv,)
    ss: np.ndarray       # (STATE,)
    dq: np.ndarray       # (4, nq) the stages' rates
    dy: np.ndarray       # (4, nv)
    ds: np.ndarray       # (4, STATE)


def make_work(nb: int, nq: int, nv: int) -> GraspWork:
    from spacearm.mission.contact import WORK_SIZE

    return GraspWork(sp.make_workspace(nb), np.zeros((nv, nv)), np.zeros((6, nv)),
                     np.zeros((NB, NB)), np.zeros(nv), np.zeros(nv), np.zeros(nv),
                     np.zeros((2, STATE_SIZE)), np.zeros((2, WORK_SIZE)), np.zeros(STAGE_SIZE),
                     np.zeros(nq), np.zeros(nv), np.zeros(STATE_SIZE), np.zeros((4, nq)),
                     np.zeros((4, nv)), np.zeros((4, STATE_SIZE)))


# ------------------------------------------------------------------ helpers

@jit(inline="always")
def _quat_matrix(q, i, out, o):
    """out[o:o+9] = the rotation of the quaternion q[i:i+4] (x, y, z, w),
    normalised first (as scipy's Rotation.from_quat)."""
    x, y, z, w = q[i + QX], q[i + QY], q[i + QZ], q[i + QW]
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    out[o + XX] = 1.0 - 2.0 * (y * y + z * z)
    out[o + XY] = 2.0 * (x * y - z * w)
    out[o + XZ] = 2.0 * (x * z + y * w)
    out[o + YX] = 2.0 * (x * y + z * w)
    out[o + YY] = 1.0 - 2.0 * (x * x + z * z)
    out[o + YZ] = 2.0 * (y * z - x * w)
    out[o + ZX] = 2.0 * (x * z - y * w)
    out[o + ZY] = 2.0 * (y * z + x * w)
    out[o + ZZ] = 1.0 - 2.0 * (x * x + y * y)


@jit(inline="always")
def _mv(R, r, vx, vy, vz):
    """R v for R row-major at R[r:r+9]."""
    return (R[r + XX] * vx + R[r + XY] * vy + R[r + XZ] * vz,
            R[r + YX] * vx + R[r + YY] * vy + R[r + YZ] * vz,
            R[r + ZX] * vx + R[r + ZY] * vy + R[r + ZZ] * vz)


@jit(inline="always")
def _mtv(R, r, vx, vy, vz):
    """R^T v."""
    return (R[r + XX] * vx + R[r + YX] * vy + R[r + ZX] * vz,
            R[r + XY] * vx + R[r + YY] * vy + R[r + ZY] * vz,
            R[r + XZ] * vx + R[r + YZ] * vy + R[r + ZZ] * vz)


@jit(inline="always")
def _rotvec(m):
    """The rotation vector of a rotation matrix, the 9-tuple ``m`` row-major
    (through its quaternion, the largest of its four candidates first, as
    scipy's from_matrix)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        w = 0.5 * math.sqrt(1.0 + tr)
        x = (m21 - m12) / (4.0 * w)
        y = (m02 - m20) / (4.0 * w)
        z = (m10 - m01) / (4.0 * w)
    elif m00 >= m11 and m00 >= m22:
        x = 0.5 * math.sqrt(1.0 + m00 - m11 - m22)
        w = (m21 - m12) / (4.0 * x)
        y = (m01 + m10) / (4.0 * x)
        z = (m02 + m20) / (4.0 * x)
    elif m11 >= m22:
        y = 0.5 * math.sqrt(1.0 - m00 + m11 - m22)
        w = (m02 - m20) / (4.0 * y)
        x = (m01 + m10) / (4.0 * y)
        z = (m12 + m21) / (4.0 * y)
    else:
        z = 0.5 * math.sqrt(1.0 - m00 - m11 + m22)
        w = (m10 - m01) / (4.0 * z)
        x = (m02 + m20) / (4.0 * z)
        y = (m12 + m21) / (4.0 * z)
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-300:
        return 0.0, 0.0, 0.0
    angle = 2.0 * math.atan2(s, w)
    return angle * x / s, angle * y / s, angle * z / s


@jit(nrt=False)
def _solve6(A, work):
    """work.v[:6] = A[:6, :6]^-1 work.k[K_HB:] (A symmetric positive definite:
    the base block of the mass matrix) by Cholesky in work.L."""
    L, b, x = work.L, work.k, work.v
    for i in range(NB):
        for j in range(i + 1):
            s = A[i, j]
            for m in range(j):
                s -= L[i, m] * L[j, m]
            if i == j:
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for i in range(NB):
        s = b[K_HB + i]
        for m in range(i):
            s -= L[i, m] * x[m]
        x[i] = s / L[i, i]
    for i in range(NB - 1, -1, -1):
        s = x[i]
        for m in range(i + 1, NB):
            s -= L[m, i] * x[m]
        x[i] = s / L[i, i]


@jit
def _frames(model, q, y, work):
    """At q, from the momentum coordinates y = (h, qd): the velocity into
    work.v (the base's solved from M v's base rows), the gripper link's
    world rotation and origin into k[K_RG], k[K_PG], its Jacobian into
    work.J and its twist (world; linear at its origin) into k[K_TW]."""
    W, H, k, v = work.W, work.H, work.k, work.v
    nv = v.shape[0]
    sp.crba(model.topo, model.body, q, W, H)      # with the forward kinematics
    RT = model.root_pose
    bi, T = model.grip_body, model.grip_pose
    for a in range(3):
        for b in range(3):
            s = 0.0
            g = 0.0
            for m in range(3):
                s += W[sp.ROOT, sp.W_OR + 3 * a + m] * RT[m, b]
                g += W[bi, sp.W_OR + 3 * a + m] * T[m, b]
            k[K_ROOT + 3 * a + b] = s
            k[K_RG + 3 * a + b] = g
        p = W[bi, sp.W_OP + a]
        for m in range(3):
            p += W[bi, sp.W_OR + 3 * a + m] * T[m, Z + 1]
        k[K_PG + a] = p
        k[K_PB + a] = T[a, Z + 1]
    # the base rows of M v from the momentum: R^T P, R^T (L - p x P)
    px, py, pz = q[FQ_P + X], q[FQ_P + Y], q[FQ_P + Z]
    Px, Py, Pz = y[MY_LIN + X], y[MY_LIN + Y], y[MY_LIN + Z]
    Lx = y[MY_ANG + X] - (py * Pz - pz * Py)
    Ly = y[MY_ANG + Y] - (pz * Px - px * Pz)
    Lz = y[MY_ANG + Z] - (px * Py - py * Px)
    a0, a1, a2 = _mtv(k, K_ROOT, Px, Py, Pz)
    b0, b1, b2 = _mtv(k, K_ROOT, Lx, Ly, Lz)
    hb = (a0, a1, a2, b0, b1, b2)
    for r in range(NB):
        s = hb[r]
        for j in range(NB, nv):
            s -= H[r, j] * y[j]
        k[K_HB + r] = s
    _solve6(H, work)
    for j in range(NB, nv):
        v[j] = y[j]
    pb = k[K_PB:K_PB + VEC3]
    sp.point_jacobian(model.topo, model.body, q, W, bi, pb, work.J)
    for r in range(6):
        s = 0.0
        for j in range(nv):
            s += work.J[r, j] * v[j]
        k[K_TW + r] = s


@jit(inline="always")
def _target_rate(grip, s, k):
    """The target's spin about its centre of mass into k[K_SPIN], its
    rotation into k[K_RT] and world angular velocity into k[K_WT], from the
    state s (angular momentum about the origin)."""
    cx, cy, cz = s[S_C + X], s[S_C + Y], s[S_C + Z]
    px, py, pz = s[S_P + X], s[S_P + Y], s[S_P + Z]
    k[K_SPIN + X] = s[S_H + X] - (cy * pz - cz * py)
    k[K_SPIN + Y] = s[S_H + Y] - (cz * px - cx * pz)
    k[K_SPIN + Z] = s[S_H + Z] - (cx * py - cy * px)
    _quat_matrix(s, S_Q, k, K_RT)
    a0, a1, a2 = _mtv(k, K_RT, k[K_SPIN + X], k[K_SPIN + Y], k[K_SPIN + Z])
    b0, b1, b2 = _mv(grip, G_IINV, a0, a1, a2)
    k[K_WT + X], k[K_WT + Y], k[K_WT + Z] = _mv(k, K_RT, b0, b1, b2)


@jit
def _wrench(contact, hold, s, work):
    """The wrench on the gripper (force, torque about its origin; world) into
    k[K_FA], the force and torque on the target (about its centre of mass)
    into k[K_FT], k[K_TT]; returns (the contact's normal force, the hold's
    force norm).  Needs :func:`_frames` and :func:`_target_rate` first."""
    k, S2, W2, grip = work.k, work.S2, work.W2, contact.grip
    if hold[H_ON] == 0.0:
        A, B = GRIPPER_ROW, TARGET_ROW
        for a in range(3):
            S2[A, S_C + a] = k[K_PG + a]
            S2[A, S_P + a] = k[K_TW + LIN + a]
            S2[A, S_H + a] = k[K_TW + ANG + a]
        for m in range(9):
            W2[A, W_R + m] = k[K_RG + m]
            W2[B, W_R + m] = k[K_RT + m]
        for m in range(STATE_SIZE):
            S2[B, m] = s[m]
        for a in range(3):
            S2[B, S_H + a] = k[K_SPIN + a]
        fn, _ = contact_forces(contact.law, contact.bodies, contact.spheres, contact.shape,
                               S2, W2, A, B)
        for m in range(6):
            k[K_FA + m] = W2[A, W_F + m]
        for a in range(3):
            k[K_FT + a] = W2[B, W_F + a]
            k[K_TT + a] = W2[B, W_F + TORQUE + a]
        return fn, 0.0
    # the hold: a spring-damper from the gripper's frame to the one it had on
    # the fixture at closure, force at the gripper's origin
    ct = (s[S_C + X], s[S_C + Y], s[S_C + Z])
    ox, oy, oz = _mv(k, K_RT, hold[H_P + X], hold[H_P + Y], hold[H_P + Z])
    pg = (k[K_PG + X], k[K_PG + Y], k[K_PG + Z])
    wt = (k[K_WT + X], k[K_WT + Y], k[K_WT + Z])
    rx, ry, rz = pg[X] - ct[X], pg[Y] - ct[Y], pg[Z] - ct[Z]
    m_t = grip[G_MASS]
    vg = (s[S_P + X] / m_t + wt[Y] * rz - wt[Z] * ry,
          s[S_P + Y] / m_t + wt[Z] * rx - wt[X] * rz,
          s[S_P + Z] / m_t + wt[X] * ry - wt[Y] * rx)
    goal = (ct[X] + ox, ct[Y] + oy, ct[Z] + oz)
    kk, dd = grip[G_K], grip[G_D]
    f = (kk * (goal[X] - pg[X]) + dd * (vg[X] - k[K_TW + LIN + X]),
         kk * (goal[Y] - pg[Y]) + dd * (vg[Y] - k[K_TW + LIN + Y]),
         kk * (goal[Z] - pg[Z]) + dd * (vg[Z] - k[K_TW + LIN + Z]))
    # D = R_goal Rg^T, R_goal = Rt rel_R
    for a in range(3):
        for b in range(3):
            g = 0.0
            for m in range(3):
                g += k[K_RT + 3 * a + m] * hold[H_R + 3 * m + b]
            k[K_GOAL + 3 * a + b] = g
    for a in range(3):
        for b in range(3):
            d = 0.0
            for m in range(3):
                d += k[K_GOAL + 3 * a + m] * k[K_RG + 3 * b + m]
            k[K_DELTA + 3 * a + b] = d
    D = K_DELTA
    ex, ey, ez = _rotvec((k[D + XX], k[D + XY], k[D + XZ], k[D + YX], k[D + YY], k[D + YZ],
                          k[D + ZX], k[D + ZY], k[D + ZZ]))
    kr, dr = grip[G_KR], grip[G_DR]
    mm = (kr * ex + dr * (wt[X] - k[K_TW + ANG + X]),
          kr * ey + dr * (wt[Y] - k[K_TW + ANG + Y]),
          kr * ez + dr * (wt[Z] - k[K_TW + ANG + Z]))
    for a in range(3):
        k[K_FA + LIN + a] = f[a]
        k[K_FA + ANG + a] = mm[a]
        k[K_FT + a] = -f[a]
    k[K_TT + X] = -mm[X] - (ry * f[Z] - rz * f[Y])
    k[K_TT + Y] = -mm[Y] - (rz * f[X] - rx * f[Z])
    k[K_TT + Z] = -mm[Z] - (rx * f[Y] - ry * f[X])
    return 0.0, math.sqrt(f[X] * f[X] + f[Y] * f[Y] + f[Z] * f[Z])


@jit
def _rates(model, contact, hold, point, tau_j, work, j):
    """The rates of the stage point ``point`` = (q, y, s) into the rows j of
    work.dq, work.dy, work.ds; returns (normal force, hold force)."""
    q, y, s = point
    k, v, tau, acc = work.k, work.v, work.tau, work.acc
    nv = v.shape[0]
    nq = q.shape[0]
    _frames(model, q, y, work)
    _target_rate(contact.grip, s, k)
    fn, fh = _wrench(contact, hold, s, work)
    J = work.J
    for r in range(nv):
        t = 0.0 if r < NB else tau_j[r - NB]
        for m in range(6):
            t += J[m, r] * k[K_FA + m]
        tau[r] = t
    sp.aba(model.topo, model.body, model.gravity, q, v, tau, work.W, acc)
    dq, dy, ds = work.dq, work.dy, work.ds
    # the robot's momentum: the wrench on the gripper (torque about the origin)
    fx, fy, fz = k[K_FA + LIN + X], k[K_FA + LIN + Y], k[K_FA + LIN + Z]
    gx, gy, gz = k[K_PG + X], k[K_PG + Y], k[K_PG + Z]
    dy[j, MY_LIN + X], dy[j, MY_LIN + Y], dy[j, MY_LIN + Z] = fx, fy, fz
    dy[j, MY_ANG + X] = gy * fz - gz * fy + k[K_FA + ANG + X]
    dy[j, MY_ANG + Y] = gz * fx - gx * fz + k[K_FA + ANG + Y]
    dy[j, MY_ANG + Z] = gx * fy - gy * fx + k[K_FA + ANG + Z]
    for r in range(NB, nv):
        dy[j, r] = acc[r]
    # the target: com, momentum, angular momentum about the origin, quaternion
    m_t = contact.grip[G_MASS]
    cx, cy, cz = s[S_C + X], s[S_C + Y], s[S_C + Z]
    tx, ty, tz = k[K_FT + X], k[K_FT + Y], k[K_FT + Z]
    for a in range(3):
        ds[j, S_C + a] = s[S_P + a] / m_t
        ds[j, S_P + a] = k[K_FT + a]
    ds[j, S_H + X] = cy * tz - cz * ty + k[K_TT + X]
    ds[j, S_H + Y] = cz * tx - cx * tz + k[K_TT + Y]
    ds[j, S_H + Z] = cx * ty - cy * tx + k[K_TT + Z]
    x_, y_, z_, w_ = s[S_Q + QX], s[S_Q + QY], s[S_Q + QZ], s[S_Q + QW]
    wx, wy, wz = k[K_WT + X], k[K_WT + Y], k[K_WT + Z]
    ds[j, S_Q + QX] = 0.5 * (w_ * wx + wy * z_ - wz * y_)    # q' = 1/2 (w, 0) q
    ds[j, S_Q + QY] = 0.5 * (w_ * wy + wz * x_ - wx * z_)
    ds[j, S_Q + QZ] = 0.5 * (w_ * wz + wx * y_ - wy * x_)
    ds[j, S_Q + QW] = 0.5 * (-x_ * wx - y_ * wy - z_ * wz)
    # the robot's configuration: p' = R v, quat' = 1/2 quat (x) (w, 0), joints
    bx, by, bz, bw = q[FQ_Q + QX], q[FQ_Q + QY], q[FQ_Q + QZ], q[FQ_Q + QW]
    R = sp.quat_to_rot(bx, by, bz, bw)
    v0, v1, v2 = v[LIN + X], v[LIN + Y], v[LIN + Z]
    for a in range(3):
        dq[j, FQ_P + a] = R[3 * a + X] * v0 + R[3 * a + Y] * v1 + R[3 * a + Z] * v2
    ox, oy, oz = v[ANG + X], v[ANG + Y], v[ANG + Z]
    dq[j, FQ_Q + QX] = 0.5 * (bw * ox + by * oz - bz * oy)
    dq[j, FQ_Q + QY] = 0.5 * (bw * oy + bz * ox - bx * oz)
    dq[j, FQ_Q + QZ] = 0.5 * (bw * oz + bx * oy - by * ox)
    dq[j, FQ_Q + QW] = 0.5 * (-bx * ox - by * oy - bz * oz)
    for r in range(NQB, nq):
        dq[j, r] = v[r - NQB + NB]
    return fn, fh


@jit(inline="always")
def _unit_base(q):
    n = math.sqrt(q[FQ_Q + QX] ** 2 + q[FQ_Q + QY] ** 2 + q[FQ_Q + QZ] ** 2
                  + q[FQ_Q + QW] ** 2)
    for m in range(4):
        q[FQ_Q + m] /= n


@jit
def observe(model, contact, state, work, report):
    """From ``state`` = (q, y, s, v): v (out) the velocity, and into
    ``report`` the bar's centre in the gripper's frame, the fixture point's
    velocity relative to the gripper (its norm, and in the gripper's frame),
    the momentum of robot and target and the target's spin (work.k keeps
    the frames: k[K_RG], k[K_PG], k[K_RT])."""
    q, y, s, v_out = state
    nv = y.shape[0]
    k = work.k
    _frames(model, q, y, work)
    _target_rate(contact.grip, s, k)
    for r in range(nv):
        v_out[r] = work.v[r]
    grip = contact.grip
    ct = (s[S_C + X], s[S_C + Y], s[S_C + Z])
    fx, fy, fz = _mv(k, K_RT, grip[G_FIX + X], grip[G_FIX + Y], grip[G_FIX + Z])
    pg = (k[K_PG + X], k[K_PG + Y], k[K_PG + Z])
    lx, ly, lz = _mtv(k, K_RG, ct[X] + fx - pg[X], ct[Y] + fy - pg[Y], ct[Z] + fz - pg[Z])
    wt = (k[K_WT + X], k[K_WT + Y], k[K_WT + Z])
    rx, ry, rz = pg[X] - ct[X], pg[Y] - ct[Y], pg[Z] - ct[Z]
    m_t = grip[G_MASS]
    ux = s[S_P + X] / m_t + wt[Y] * rz - wt[Z] * ry - k[K_TW + LIN + X]
    uy = s[S_P + Y] / m_t + wt[Z] * rx - wt[X] * rz - k[K_TW + LIN + Y]
    uz = s[S_P + Z] / m_t + wt[X] * ry - wt[Y] * rx - k[K_TW + LIN + Z]
    vrel = math.sqrt(ux * ux + uy * uy + uz * uz)
    report[R_LOCAL + X], report[R_LOCAL + Y], report[R_LOCAL + Z] = lx, ly, lz
    report[R_VREL] = vrel
    a0, a1, a2 = _mtv(k, K_RG, ux, uy, uz)
    report[R_VLOCAL + X], report[R_VLOCAL + Y], report[R_VLOCAL + Z] = a0, a1, a2
    # the momentum of robot and target, the target's spin
    M = report[R_MOM:R_MOM + VEC6]
    sp.momentum(model.topo, model.body, q, v_out, work.W, M)
    px, py, pz = s[S_P + X], s[S_P + Y], s[S_P + Z]
    M[LIN + X] += px
    M[LIN + Y] += py
    M[LIN + Z] += pz
    M[ANG + X] += ct[Y] * pz - ct[Z] * py + k[K_SPIN + X]
    M[ANG + Y] += ct[Z] * px - ct[X] * pz + k[K_SPIN + Y]
    M[ANG + Z] += ct[X] * py - ct[Y] * px + k[K_SPIN + Z]
    for a in range(3):
        report[R_SPIN + a] = k[K_SPIN + a]


@jit
def grasp_step(model, contact, hold, state, tau_j, h, work, report):
    """One RK4 step of ``h`` [s] of ``state`` = (q, y, s, v) in place under
    the joint torques ``tau_j`` (held), with the hold ``hold`` (:data:`HOLD`);
    v (out) the velocity at the step's end.  ``report`` (:data:`REPORT`):
    the normal and hold forces at the step's start, the bar's centre in the
    gripper's frame and the relative speed there at its end, whether the
    jaws closed at this step (not holding, armed, the closure condition
    met: the hold is then set), the momentum of robot and target, the
    target's spin about its centre of mass."""
    q, y, s, v_out = state
    nq, nv = q.shape[0], y.shape[0]
    qs, ys, ss, dq, dy, ds = work.qs, work.ys, work.ss, work.dq, work.dy, work.ds
    fn, fh = _rates(model, contact, hold, (q, y, s), tau_j, work, 0)
    for j in range(1, 4):
        a = RK4_A[j] * h
        for r in range(nq):
            qs[r] = q[r] + a * dq[j - 1, r]
        _unit_base(qs)
        for r in range(nv):
            ys[r] = y[r] + a * dy[j - 1, r]
        for r in range(STATE_SIZE):
            ss[r] = s[r] + a * ds[j - 1, r]
        _rates(model, contact, hold, (qs, ys, ss), tau_j, work, j)
    c = h / 6.0
    for r in range(nq):
        acc = 0.0
        for j in range(4):
            acc += RK4_W[j] * dq[j, r]
        q[r] = q[r] + c * acc
    _unit_base(q)
    for r in range(nv):
        acc = 0.0
        for j in range(4):
            acc += RK4_W[j] * dy[j, r]
        y[r] = y[r] + c * acc
    for r in range(STATE_SIZE):
        acc = 0.0
        for j in range(4):
            acc += RK4_W[j] * ds[j, r]
        s[r] = s[r] + c * acc
    n = math.sqrt(s[S_Q + QX] ** 2 + s[S_Q + QY] ** 2 + s[S_Q + QZ] ** 2 + s[S_Q + QW] ** 2)
    for m in range(4):
        s[S_Q + m] /= n
    # at the step's end: the velocity, the frames, the closure and failure checks
    observe(model, contact, state, work, report)
    k, grip = work.k, contact.grip
    report[R_FN] = fn
    report[R_FH] = fh
    lx, ly, lz = report[R_LOCAL + X], report[R_LOCAL + Y], report[R_LOCAL + Z]
    vrel = report[R_VREL]
    rx = k[K_PG + X] - s[S_C + X]
    ry = k[K_PG + Y] - s[S_C + Y]
    rz = k[K_PG + Z] - s[S_C + Z]
    report[R_CLOSED] = 0.0
    # the failures (the first of them names the outcome), then the closure
    if fn > 0.0:
        hold[H_TOUCHED] = 1.0
    fail = FAIL_NONE
    nqj = q.shape[0] - NQB
    out_of_range = False
    for j in range(nqj):
        if q[NQB + j] < model.lower[j] or q[NQB + j] > model.upper[j]:
            out_of_range = True
    if max(fn, fh) > grip[G_FMAX]:
        fail = FAIL_FORCE
    elif out_of_range:
        fail = FAIL_JOINT
    elif hold[H_ON] == 0.0 and hold[H_TOUCHED] == 1.0 \
            and math.sqrt(lx * lx + ly * ly + lz * lz) > grip[G_PUSH]:
        fail = FAIL_PUSHED
    report[R_FAIL] = fail
    if fail != FAIL_NONE:
        hold[H_ARMED] = 0.0
    if hold[H_ON] == 0.0 and hold[H_ARMED] == 1.0 and math.hypot(lx, ly) < grip[G_TOL] \
            and abs(lz) < grip[G_HALF] and vrel < grip[G_SPEED]:
        hold[H_ON] = 1.0
        report[R_CLOSED] = 1.0
        a0, a1, a2 = _mtv(k, K_RT, rx, ry, rz)
        hold[H_P + X], hold[H_P + Y], hold[H_P + Z] = a0, a1, a2
        for a in range(3):
            for b in range(3):
                g = 0.0
                for m in range(3):
                    g += k[K_RT + 3 * m + a] * k[K_RG + 3 * m + b]
                hold[H_R + 3 * a + b] = g


@jit(inline="always")
def _log_row(tree, state, W, logs, k):
    """Row k of the logs (Q, V, P, U): the configuration, the velocity and
    the momentum of ``state`` = (q, v) on ``tree`` = (topo, body, gravity)."""
    topo, body, _ = tree
    q, v = state
    Q, V, P, _ = logs
    for r in range(q.shape[0]):
        Q[k, r] = q[r]
    for r in range(v.shape[0]):
        V[k, r] = v[r]
    sp.momentum(topo, body, q, v, W, P[k])


@jit(inline="always")
def _hold_last_torque(U, n):
    """U[n] = U[n - 1]: the last row repeats the torque held over the last step."""
    if n > 0:
        for i in range(U.shape[1]):
            U[n, i] = U[n - 1, i]


@jit
def damped_run(tree, state, D, h, logs, work):
    """The locked system under the joint damping ``tau = -D qd``: ``tree`` =
    (topo, body, gravity), ``state`` = (q, v) in place, RK4 steps of ``h``
    by :func:`spacearm.models.spatial.rk4_step` (the Robot's own step),
    ``logs`` = (Q, V, P, U) the configuration, velocity, momentum and joint
    torques at every step (rows 0 .. n, the torque held over step k in
    U[k], U[n] = U[n - 1]); ``work`` = (W, scratch, tau)."""
    topo, body, gravity = tree
    q, v = state
    Q, _, _, U = logs
    W, scratch, tau = work
    n = Q.shape[0] - 1
    nv = v.shape[0]
    for k in range(n + 1):
        _log_row(tree, state, W, logs, k)
        if k == n:
            break
        for r in range(NB):
            tau[r] = 0.0
        for i in range(nv - NB):
            t = 0.0
            for j in range(nv - NB):
                t -= D[i, j] * v[NB + j]
            tau[NB + i] = t
            U[k, i] = t
        sp.rk4_step(topo, body, gravity, (q, v), (tau, tau, tau), h, (W, scratch))
    _hold_last_torque(U, n)


@cache
def _law_run(CTRL: int, MODEL: int, VERSION: int):
    """The locked system under the registered controller ``CTRL`` (model
    backend ``MODEL``): :func:`law_driven`'s compiled loop, one per pair
    (the controller's step is the kernel's, :func:`kernel.controller_step`)."""
    kernel.prepare(MODEL, MODEL)   # what the model's backend calls through slots
    def law_run(c, model, tree, state, qr, clock, logs, work):
        """``c``, ``model``: the controller's arrays and model bundle
        (:class:`~spacearm.simulation.once.ControllerSample`'s); ``tree`` =
        (topo, body, gravity) of the locked robot, ``state`` = (q, v) in
        place, ``qr`` the joint set-point (rates and accelerations zero);
        ``clock`` = (t (n + 1,), h, substeps): the law's torque held over
        each period, the plant by ``substeps`` RK4 steps of ``h``
        (:func:`spacearm.models.spatial.rk4_step`, the Robot's own step);
        ``logs`` = (Q, V, P, U) as :func:`damped_run` fills them; ``work`` =
        (W, scratch, tau, y, r, tau_j)."""
        if VERSION < 0:  # never: ties the cache entry to the source version
            return
        topo, body, gravity = tree
        q, v = state
        T, h, substeps = clock
        Q, _, _, U = logs
        W, scratch, tau, y, r, tj = work
        n = Q.shape[0] - 1
        nv = v.shape[0]
        nj = nv - NB
        for k in range(n + 1):
            _log_row(tree, state, W, logs, k)
            if k == n:
                break
            for i in range(nj):
                y[i] = q[NQB + i]
                y[nj + i] = v[NB + i]
                r[i] = qr[i]
                r[nj + i] = 0.0
                r[2 * nj + i] = 0.0
            for i in range(c.log.shape[0]):
                c.log[i] = np.nan
            kernel.controller_step(CTRL, c, model, T[k], y, r, tj)
            for i in range(NB):
                tau[i] = 0.0
            for i in range(nj):
                tau[NB + i] = tj[i]
                U[k, i] = tj[i]
            for _ in range(substeps):
                sp.rk4_step(topo, body, gravity, (q, v), (tau, tau, tau), h, (W, scratch))
        _hold_last_torque(U, n)
    return jit(unique_cache_name(law_run, "law_run", CTRL, MODEL))


def law_driven(robot, q, v, law, qr, times: np.ndarray, period: float, substeps: int):
    """The locked ``robot`` (free base) from (q, v) under the registered law
    ``law`` (a :class:`~spacearm.simulation.once.ControllerSample`, its
    state carried on) about the joint set-point ``qr``, on the grid ``times``
    (evenly spaced by the control ``period``), the plant at ``substeps`` RK4
    steps of ``period / substeps``: (Q, V, P, U), as :func:`damped` gives
    them."""
    nq, nv = robot.nq, robot.nv
    tree = robot.tree
    n = len(times) - 1
    nj = nv - NB
    Q, V = np.empty((n + 1, nq)), np.empty((n + 1, nv))
    P, U = np.empty((n + 1, 6)), np.zeros((n + 1, nj))
    h = float(period) / substeps
    work = (sp.make_workspace(tree.topo.shape[0]), np.zeros(sp.rk4_scratch_size(nq, nv)),
            np.zeros(nv), np.zeros(2 * nj), np.zeros(3 * nj), np.zeros(nj))
    fn = _law_run(law.controller.code, law.controller.model.backend.code, version())
    fn(law._c, law._model, (tree.topo, tree.body, np.asarray(robot.gravity, float)),
       (np.array(q, float), np.array(v, float)), np.ascontiguousarray(qr, float),
       (np.ascontiguousarray(times, float), h, int(substeps)), (Q, V, P, U), work)
    return Q, V, P, U


GAIN_KP, GAIN_KD = 0, 1   # TrackingLaw.gains


class TrackingLaw(NamedTuple):
    """The approach's joint torques: the plan's torque ``ff`` on its grid
    ``t_ff`` plus ``Hs (kp (q_r - q) + kd (qd_r - qd))``, the references
    ``q_ref``, ``qd_ref`` on the grid ``t_ref``, linearly interpolated (as
    ``np.interp``); ``gains`` = [kp, kd] (an array: numba's parallel loops
    take no tuples of floats)."""

    t_ref: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    t_ff: np.ndarray
    ff: np.ndarray
    Hs: np.ndarray
    gains: np.ndarray


@jit(inline="always")
def _bracket(t, xp):
    """(j, u) for ``np.interp``'s arithmetic at t on the grid xp: j the left
    node, u = t - xp[j] (-1, 0: before the grid; j the last node: after it)."""
    n = xp.shape[0]
    first = 0
    if t <= xp[first]:
        return first, 0.0
    if t >= xp[n - 1]:
        return n - 1, 0.0
    j = np.searchsorted(xp, t, side="right") - 1
    return j, t - xp[j]


@jit(inline="always")
def _lerp(fp, xp, j, u, c):
    """np.interp of column c of fp at the bracket (j, u)."""
    if u == 0.0:
        return fp[j, c]
    slope = (fp[j + 1, c] - fp[j, c]) / (xp[j + 1] - xp[j])
    return slope * u + fp[j, c]


@jit
def tracked_run(tree, state, law, clock, logs, work):
    """The approach: the Robot's RK4 (:func:`spacearm.models.spatial.rk4_step`)
    under the :class:`TrackingLaw`'s torques, held over each step.
    ``tree`` = (topo, body, gravity), ``state`` = (q, v) in place, ``clock``
    = (t (n + 1,), h); ``logs`` = (Q, V, P, U): the configuration, velocity,
    momentum (the robot's added to what P holds) and the joint torques at
    every step (U[n] = 0); ``work`` = (W, scratch, tau, m6, e)."""
    topo, body, gravity = tree
    q, v = state
    T, h = clock
    Q, V, P, U = logs
    W, scratch, tau, m6, e = work
    n = T.shape[0] - 1
    nv = v.shape[0]
    nj = nv - NB
    for k in range(n + 1):
        for r in range(q.shape[0]):
            Q[k, r] = q[r]
        for r in range(nv):
            V[k, r] = v[r]
        sp.momentum(topo, body, q, v, W, m6)
        for r in range(6):
            P[k, r] += m6[r]
        if k == n:
            break
        for r in range(NB):
            tau[r] = 0.0
        _tracking(law, T[k], q, v, tau[NB:], e)
        for i in range(nj):
            U[k, i] = tau[NB + i]
        sp.rk4_step(topo, body, gravity, (q, v), (tau, tau, tau), h, (W, scratch))


# ----------------------------------------------- a batch (the environment)

class EnvBatch(NamedTuple):
    """N systems of one task (the Gymnasium environment): states q (N, nq),
    y (N, nv), s (N, STATE), v (N, nv), the holds (N, HOLD), the reports
    (N, REPORT), the residual torques (N, nj) [N m], the step counters
    from t0 (N,) int, the outcome codes (N,) int (:data:`RUNNING`,
    gripper.OUTCOMES' index, :data:`DIVERGED`), the active flags (N,), and
    the peak contact or hold force of the current env step (N,)."""

    q: np.ndarray
    y: np.ndarray
    s: np.ndarray
    v: np.ndarray
    hold: np.ndarray
    report: np.ndarray
    residual: np.ndarray
    k: np.ndarray
    outcome: np.ndarray
    active: np.ndarray
    peak: np.ndarray


RUNNING, HELD, DIVERGED = -1, 0, 5


class BatchWork(NamedTuple):
    """:class:`GraspWork` for N systems (each array with a leading N axis),
    and the joint torques (N, nj), PD errors (N, nj)."""

    W: np.ndarray
    H: np.ndarray
    J: np.ndarray
    L: np.ndarray
    tau: np.ndarray
    acc: np.ndarray
    v: np.ndarray
    S2: np.ndarray
    W2: np.ndarray
    k: np.ndarray
    qs: np.ndarray
    ys: np.ndarray
    ss: np.ndarray
    dq: np.ndarray
    dy: np.ndarray
    ds: np.ndarray
    tj: np.ndarray
    e: np.ndarray


def make_batch_work(n_envs: int, nb: int, nq: int, nv: int) -> BatchWork:
    one = make_work(nb, nq, nv)
    nj = nv - NB
    return BatchWork(*(np.zeros((n_envs, *a.shape)) for a in one),
                     np.zeros((n_envs, nj)), np.zeros((n_envs, nj)))


@jit(inline="always")
def _tracking(law, t, q, v, tj, e):
    """tj = the :class:`TrackingLaw`'s joint torques at t (as tracked_run)."""
    kp, kd = law.gains[GAIN_KP], law.gains[GAIN_KD]
    nj = tj.shape[0]
    j, u = _bracket(t, law.t_ref)
    for i in range(nj):
        qr = _lerp(law.q_ref, law.t_ref, j, u, i)
        qdr = _lerp(law.qd_ref, law.t_ref, j, u, i)
        e[i] = kp * (qr - q[NQB + i]) + kd * (qdr - v[NB + i])
    j, u = _bracket(t, law.t_ff)
    for i in range(nj):
        acc = 0.0
        for m in range(nj):
            acc += law.Hs[i, m] * e[m]
        tj[i] = _lerp(law.ff, law.t_ff, j, u, i) + acc


@jit
def _advance(model, contact, law, envs, b, clock, work):
    """System b of :func:`batch_run`."""
    t0, h, n_sub = clock
    wk = GraspWork(work.W[b], work.H[b], work.J[b], work.L[b], work.tau[b], work.acc[b],
                   work.v[b], work.S2[b], work.W2[b], work.k[b], work.qs[b], work.ys[b],
                   work.ss[b], work.dq[b], work.dy[b], work.ds[b])
    q, y, s, v = envs.q[b], envs.y[b], envs.s[b], envs.v[b]
    hold, report, tj, e = envs.hold[b], envs.report[b], work.tj[b], work.e[b]
    peak = 0.0
    steps = envs.k[b]
    outcome = RUNNING
    for _ in range(n_sub):
        t = t0 + h * steps
        if law.t_ref.shape[0] > 0:
            _tracking(law, t, q, v, tj, e)
        else:
            for i in range(tj.shape[0]):
                tj[i] = 0.0
        for i in range(tj.shape[0]):
            tj[i] += envs.residual[b, i]
        grasp_step(model, contact, hold, (q, y, s, v), tj, h, wk, report)
        steps += 1
        peak = max(peak, report[R_FN], report[R_FH])
        finite = True
        for r in range(q.shape[0]):
            if not math.isfinite(q[r]):
                finite = False
        for r in range(v.shape[0]):
            if not math.isfinite(v[r]):
                finite = False
        if not finite:
            outcome = DIVERGED
            break
        if report[R_FAIL] != FAIL_NONE:
            outcome = int(report[R_FAIL])
            break
        if report[R_CLOSED] == 1.0:
            outcome = HELD
            break
    envs.k[b] = steps
    envs.outcome[b] = outcome
    envs.peak[b] = peak


@jit(parallel=True)
def batch_run(model, contact, law, envs, clock, work):
    """One environment step of every active system of ``envs``
    (:class:`EnvBatch`): ``clock`` = (t0, h, n_sub): n_sub grasp steps of h,
    each under the tracking law's torque at its time ``t0 + k h`` plus the
    system's residual (an empty plan: the residual alone); a system stops at
    its outcome (the jaws close, a failure, a non-finite state)."""
    for b in prange(envs.q.shape[0]):
        if envs.active[b] and envs.outcome[b] == RUNNING:
            _advance(model, contact, law, envs, b, clock, work)


# ------------------------------------------------------------- Python side

def pack(robot, target, fixture, law, gripper) -> tuple[GraspModel, GraspContact]:
    """The bundles of a robot (free base), a target, its fixture, the contact
    law and the gripper."""
    from spacearm.mission.contact import BODY, shape_row
    from spacearm.validation import SpacearmError

    if robot.base != "free" or robot.coupled:
        raise SpacearmError(f"robot: the 3-D grasp needs a free base and no coupled mimic "
                            f"joints; {robot.name} has a {robot.base} base"
                            + (" and coupled mimic joints" if robot.coupled else ""))
    tree = robot.tree
    k = tree.link_names.index(gripper.link)
    model = GraspModel(tree.topo, tree.body, np.asarray(robot.gravity, float),
                       int(tree.link_body[k]), np.ascontiguousarray(tree.link_pose[k]),
                       np.ascontiguousarray(tree.link_pose[0]),
                       np.asarray(tree.lower, float), np.asarray(tree.upper, float))
    bodies = np.zeros((2, BODY.head_size))
    bodies[0] = BODY.pack(0, mass=1.0, inertia_inv=np.eye(3).reshape(9))
    bodies[1] = BODY.pack(0, mass=target.mass, inertia_inv=target.inertia_inv.reshape(9))
    grip = GRIP.pack(0, stiffness=gripper.stiffness, damping=gripper.damping,
                     rot_stiffness=gripper.rot_stiffness, rot_damping=gripper.rot_damping,
                     mass=target.mass, inertia_inv=target.inertia_inv.reshape(9),
                     fixture=fixture.position - target.com,
                     tolerance=gripper.capture_tolerance, speed=gripper.capture_speed,
                     half_length=0.5 * fixture.length, force_limit=gripper.force_limit,
                     push=gripper.push_distance)
    contact = GraspContact(law.vector(), bodies, np.ascontiguousarray(gripper.spheres(fixture)),
                           shape_row(fixture, target.com), grip)
    return model, contact


def damped(robot, q, v, D, h: float, n: int):
    """:func:`damped_run` of ``robot`` (free base) from (q, v) for n steps:
    (Q, V, P, U)."""
    nq, nv = robot.nq, robot.nv
    tree = robot.tree
    Q, V = np.empty((n + 1, nq)), np.empty((n + 1, nv))
    P, U = np.empty((n + 1, 6)), np.zeros((n + 1, nv - NB))
    work = (sp.make_workspace(tree.topo.shape[0]), np.zeros(sp.rk4_scratch_size(nq, nv)),
            np.zeros(nv))
    damped_run((tree.topo, tree.body, np.asarray(robot.gravity, float)),
               (np.array(q, float), np.array(v, float)), np.ascontiguousarray(D, float),
               float(h), (Q, V, P, U), work)
    return Q, V, P, U


def tracked(robot, q, v, law: TrackingLaw, times: np.ndarray, P: np.ndarray):
    """:func:`tracked_run` of ``robot`` (free base) from (q, v) on the grid
    ``times`` (evenly spaced), the momentum added to ``P`` (n + 1, 6):
    (Q, V, P, U)."""
    nq, nv = robot.nq, robot.nv
    tree = robot.tree
    n = len(times) - 1
    Q, V, U = np.empty((n + 1, nq)), np.empty((n + 1, nv)), np.zeros((n + 1, nv - NB))
    h = float(times[1] - times[0]) if n else 0.0
    work = (sp.make_workspace(tree.topo.shape[0]), np.zeros(sp.rk4_scratch_size(nq, nv)),
            np.zeros(nv), np.zeros(6), np.zeros(nv - NB))
    tracked_run((tree.topo, tree.body, np.asarray(robot.gravity, float)),
                (np.array(q, float), np.array(v, float)), law,
                (np.ascontiguousarray(times, float), h), (Q, V, P, U), work)
    return Q, V, P, U


__all__ = ["DIVERGED", "GRIP", "HELD", "HOLD", "REPORT", "RUNNING", "BatchWork", "EnvBatch",
           "GraspContact", "GraspModel", "GraspWork", "TrackingLaw", "batch_run",
           "make_batch_work", "observe",
           "damped", "damped_run", "grasp_step", "law_driven", "make_work", "pack", "tracked",
           "tracked_run"]
