"""Compiled rigid-body algorithms for kinematic trees (Featherstone, numba).

A tree is two arrays with named layouts, built by :mod:`spacearm.models.urdf`:

* ``topo`` (nb, TOPO_SIZE) int, columns :data:`TOPO`: parent body (-1: the
  world), joint type, index of the joint's first coordinate in ``q`` and in
  ``v``;
* ``body`` (nb, BODY_SIZE) float, columns :data:`BODY`: joint axis, the
  joint's placement in the parent (rotation, translation), mass, centre of
  mass, rotational inertia about the centre of mass, and the 6x6 spatial
  inertia about the body origin.

Bodies are numbered so that a parent comes before its children.

Conventions are Pinocchio's, so that numbers compare directly:

* spatial vectors are (linear, angular); a body's velocity is expressed in
  its own frame, at its origin;
* the pose of body i in its parent is ``(R, p) = (R_t R_J(q), p_t + R_t p_J(q))``
  (URDF: the joint frame is the child frame);
* ``J_FREE`` (the root of a free-flying robot): ``q = (x, y, z, qx, qy, qz, qw)``
  the base pose in the world, ``v = (v, w)`` its velocity in the base frame;
  its motion subspace is the identity;
* gravity enters as an acceleration ``-g`` of the world (RNEA, ABA).

Every function takes a preallocated workspace ``W`` (nb + 1, W_SIZE) from
:func:`make_workspace`, columns :data:`WORKSPACE` (the last row is scratch,
:data:`SCRATCH`), and allocates nothing.  Entries inside a field are named
by the components of :mod:`spacearm.layout` (``W[i, W_V + ANG + Z]``).

References
----------
Featherstone, R. (2008). Rigid Body Dynamics Algorithms. Springer. (RNEA
Table 5.1, CRBA Table 6.2, ABA Table 7.1.)
Carpentier, J. et al. (2019). The Pinocchio C++ library. IEEE/SICE SII.
"""

from __future__ import annotations

import math

import numpy as np

from spacearm._fastmath import sincos
from spacearm._jit import jit, view
from spacearm.layout import (
    ANG,
    LIN,
    MAT3,
    MAT6,
    SYM3,
    SYM_XX,
    SYM_XY,
    SYM_XZ,
    SYM_YY,
    SYM_YZ,
    SYM_ZZ,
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

# ---- joint types
J_REVOLUTE = 0
J_PRISMATIC = 1
J_FREE = 2

ROOT = 0   # the root body's row (bodies are numbered parents first)

# ---- topo columns (int)
TOPO = Layout("topo", head=(
    ("parent", 1),
    ("jtype", 1),
    ("qi", 1),     # first coordinate in q
    ("vi", 1),     # first coordinate in v
))
TOPO_SIZE, T_PARENT, T_JTYPE, T_QI, T_VI = TOPO.constants()

# ---- body columns
BODY = Layout("body", head=(
    ("axis", VEC3),   # joint axis, unit, in the joint (child) frame
    ("rot", MAT3),    # R_t: joint placement rotation in the parent
    ("pos", VEC3),    # p_t: joint placement translation in the parent
    ("mass", 1),
    ("com", VEC3),    # centre of mass in the body frame
    ("icom", MAT3),   # rotational inertia about the centre of mass
    ("i6", MAT6),     # spatial inertia about the body origin
))
BODY_SIZE, B_AXIS, B_ROT, B_POS, B_MASS, B_COM, B_ICOM, B_I6 = BODY.constants()

# ---- workspace columns (one row per body, one scratch row)
WORKSPACE = Layout("workspace", head=(
    ("r", MAT3),      # rotation of the body in its parent
    ("p", VEC3),      # translation of the body in its parent
    ("or", MAT3),     # rotation in the world
    ("op", VEC3),     # origin in the world
    ("v", VEC6),      # spatial velocity, body frame
    ("a", VEC6),      # spatial acceleration, or the velocity product c (ABA)
    ("f", VEC6),      # spatial force; p^A in ABA
    ("ia", MAT6),     # spatial inertia: composite (CRBA) or articulated (ABA)
    ("u", VEC6),      # U = I^A S of a one-DOF joint (ABA); the joint's axis line (CRBA)
    ("d", 1),         # D = S^T U of a one-DOF joint (spatial.aba keeps 1 / D here)
    ("uu", 1),        # u = tau - S^T p^A
    ("orel", VEC3),   # origin relative to its root's, world axes (CRBA)
))
(W_SIZE, W_R, W_P, W_OR, W_OP, W_V, W_A, W_F, W_IA, W_U, W_D,
 W_UU, W_OREL) = WORKSPACE.constants()
# the scratch row (the last): two 6x6 matrices and two 6-vectors
SCRATCH = Layout("workspace scratch row", head=(
    ("m1", MAT6),
    ("m2", MAT6),
    ("vec", VEC6),
    ("vec2", VEC6),
))
SCRATCH_SIZE, S_M1, S_M2, S_VEC, S_VEC2 = SCRATCH.constants()
assert SCRATCH_SIZE <= W_SIZE
# the scratch of _inertia_to_parent_add: the rotated 3x3 blocks A', B', D'
# of an inertia (consecutive: the loop over them steps by 9), then Y
ROTATED = Layout("rotated inertia blocks", head=(
    ("a", MAT3), ("b", MAT3), ("d", MAT3), ("y", MAT3)))
ROTATED_SIZE, RB_A, RB_B, RB_D, RB_Y = ROTATED.constants()


def make_workspace(nb: int) -> np.ndarray:
    return np.zeros((nb + 1, W_SIZE))


# ----------------------------------------------------------------- kinematics

@jit(inline="always")
def _axis_rotation(ax, ay, az, th):
    s, c = sincos(th)
    k = 1.0 - c
    return (c + ax * ax * k, ax * ay * k - az * s, ax * az * k + ay * s,
            ay * ax * k + az * s, c + ay * ay * k, ay * az * k - ax * s,
            az * ax * k - ay * s, az * ay * k + ax * s, c + az * az * k)


@jit(inline="always")
def quat_to_rot(x, y, z, w):
    """Rotation matrix (row-major 9-tuple) of the unit quaternion (x, y, z, w)."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))


@jit(inline="always")
def _local_pose(topo, body, q, qo, W, i):
    """Pose of body i in its parent (W_R, W_P) at the configuration q[qo:]."""
    jt = topo[i, T_JTYPE]
    qi = qo + topo[i, T_QI]
    if jt == J_FREE:
        r = quat_to_rot(q[qi + 3], q[qi + 4], q[qi + 5], q[qi + 6])
        for k in range(9):
            W[i, W_R + k] = r[k]
        for k in range(3):
            W[i, W_P + k] = q[qi + k]
    elif jt == J_REVOLUTE:
        ax, ay, az = body[i, B_AXIS + X], body[i, B_AXIS + Y], body[i, B_AXIS + Z]
        if (ax == 0.0) + (ay == 0.0) + (az == 0.0) == 2:
            # about a coordinate axis m (most URDF joints): R_t R_J turns
            # R_t's other two columns k, l (k, l, m right-handed) into each
            # other, k -> c k + s l, l -> c l - s k
            th = q[qi] * (ax + ay + az)   # the axis is +-e_m
            s, c = sincos(th)
            kk = Y if ax != 0.0 else (Z if ay != 0.0 else X)
            ll = Z if ax != 0.0 else (X if ay != 0.0 else Y)
            mm = X if ax != 0.0 else (Y if ay != 0.0 else Z)
            for a in range(3):
                rk = body[i, B_ROT + 3 * a + kk]
                rl = body[i, B_ROT + 3 * a + ll]
                W[i, W_R + 3 * a + kk] = c * rk + s * rl
                W[i, W_R + 3 * a + ll] = c * rl - s * rk
                W[i, W_R + 3 * a + mm] = body[i, B_ROT + 3 * a + mm]
        else:
            r = _axis_rotation(ax, ay, az, q[qi])
            for a in range(3):
                for b in range(3):
                    s = 0.0
                    for k in range(3):
                        s += body[i, B_ROT + 3 * a + k] * r[3 * k + b]
                    W[i, W_R + 3 * a + b] = s
        for a in range(3):
            W[i, W_P + a] = body[i, B_POS + a]
    else:  # prismatic: translation along the axis
        for k in range(9):
            W[i, W_R + k] = body[i, B_ROT + k]
        for a in range(3):
            s = body[i, B_POS + a]
            for k in range(3):
                s += body[i, B_ROT + 3 * a + k] * body[i, B_AXIS + k] * q[qi]
            W[i, W_P + a] = s


@jit(inline="always")
def _world_pose(topo, W, i):
    """Pose of body i in the world (W_OR, W_OP), after its parent's."""
    p = topo[i, T_PARENT]
    if p < 0:
        for k in range(9):
            W[i, W_OR + k] = W[i, W_R + k]
        for k in range(3):
            W[i, W_OP + k] = W[i, W_P + k]
    else:
        for a in range(3):
            for b in range(3):
                s = 0.0
                for k in range(3):
                    s += W[p, W_OR + 3 * a + k] * W[i, W_R + 3 * k + b]
                W[i, W_OR + 3 * a + b] = s
            s = W[p, W_OP + a]
            for k in range(3):
                s += W[p, W_OR + 3 * a + k] * W[i, W_P + k]
            W[i, W_OP + a] = s


# the algorithms are calls of their own, never forced inline (spacearm._jit.shared)
@jit(nrt=False, forceinline=False)
def forward_kinematics(topo, body, q, W):
    """Pose of every body in its parent (W_R, W_P) and in the world (W_OR, W_OP)."""
    for i in range(topo.shape[0]):
        _local_pose(topo, body, q, 0, W, i)
        _world_pose(topo, W, i)


# --------------------------------------------------- spatial transformations
# The helpers address every 6-vector and 6x6 matrix as (array, row, column
# offset), never as a slice: numba gives each slice its own reference to the
# array's memory and updates the count atomically when the slice is made and
# dropped, which cost more than the arithmetic here (hundreds of updates per
# ABA call), and the threads of a batch update one shared count.

@jit(inline="always")
def _motion_to_child(W, i, sr, sc, dr, dc):
    """W[dr, dc:dc+6] = the motion vector W[sr, sc:sc+6] (parent frame) in
    body i's frame (source and destination apart)."""
    vx = (W[sr, sc + LIN + X] + W[sr, sc + ANG + Y] * W[i, W_P + Z]
          - W[sr, sc + ANG + Z] * W[i, W_P + Y])
    vy = (W[sr, sc + LIN + Y] + W[sr, sc + ANG + Z] * W[i, W_P + X]
          - W[sr, sc + ANG + X] * W[i, W_P + Z])
    vz = (W[sr, sc + LIN + Z] + W[sr, sc + ANG + X] * W[i, W_P + Y]
          - W[sr, sc + ANG + Y] * W[i, W_P + X])
    wx, wy, wz = W[sr, sc + ANG + X], W[sr, sc + ANG + Y], W[sr, sc + ANG + Z]
    for a in range(3):   # R^T: column a of R
        W[dr, dc + LIN + a] = (W[i, W_R + XX + a] * vx + W[i, W_R + YX + a] * vy
                               + W[i, W_R + ZX + a] * vz)
        W[dr, dc + ANG + a] = (W[i, W_R + XX + a] * wx + W[i, W_R + YX + a] * wy
                               + W[i, W_R + ZX + a] * wz)


@jit(inline="always")
def _force_to_parent_add(W, i, sr, sc, dr, dc):
    """W[dr, dc:dc+6] += the force W[sr, sc:sc+6] (body i's frame) in the
    parent frame."""
    s0, s1, s2 = W[sr, sc + LIN + X], W[sr, sc + LIN + Y], W[sr, sc + LIN + Z]
    s3, s4, s5 = W[sr, sc + ANG + X], W[sr, sc + ANG + Y], W[sr, sc + ANG + Z]
    fx = W[i, W_R + XX] * s0 + W[i, W_R + XY] * s1 + W[i, W_R + XZ] * s2
    fy = W[i, W_R + YX] * s0 + W[i, W_R + YY] * s1 + W[i, W_R + YZ] * s2
    fz = W[i, W_R + ZX] * s0 + W[i, W_R + ZY] * s1 + W[i, W_R + ZZ] * s2
    nx = W[i, W_R + XX] * s3 + W[i, W_R + XY] * s4 + W[i, W_R + XZ] * s5
    ny = W[i, W_R + YX] * s3 + W[i, W_R + YY] * s4 + W[i, W_R + YZ] * s5
    nz = W[i, W_R + ZX] * s3 + W[i, W_R + ZY] * s4 + W[i, W_R + ZZ] * s5
    px, py, pz = W[i, W_P + X], W[i, W_P + Y], W[i, W_P + Z]
    W[dr, dc + LIN + X] += fx
    W[dr, dc + LIN + Y] += fy
    W[dr, dc + LIN + Z] += fz
    W[dr, dc + ANG + X] += nx + py * fz - pz * fy
    W[dr, dc + ANG + Y] += ny + pz * fx - px * fz
    W[dr, dc + ANG + Z] += nz + px * fy - py * fx


@jit(inline="always")
def _inertia_to_parent_add(W, i, sr, sc, dr, dc, tr, tc):
    """W[dr, dc:dc+36] += X* Ic X^-1, Ic = W[sr, sc:sc+36]: a symmetric 6x6
    inertia of body i in its parent's frame.

    Ic = [[A, B], [B^T, D]] (linear, angular blocks).  Rotated blocks
    A' = R A R^T, B' = R B R^T, D' = R D R^T, then the shift by P = [p]x:
    top-right Y = B' - A' P, bottom-right D' + P Y - B'^T P.  W[tr, tc:tc+36]
    is scratch (:data:`ROTATED`: A', B', D', then Y)."""
    # T[0:9] = A', T[9:18] = B', T[18:27] = D'  (R M R^T, M = 3x3 block at
    # (r0, c0)); A' and D' are symmetric: their upper triangles, mirrored
    for blk in range(3):
        r0 = LIN if blk < 2 else ANG
        c0 = LIN if blk == 0 else ANG
        for a in range(3):
            # m_a = row a of R M: (R M)[a, k] = sum_l R[a, l] M[l, k]
            m0 = (W[i, W_R + 3 * a + X] * W[sr, sc + 6 * (r0 + X) + c0 + X]
                  + W[i, W_R + 3 * a + Y] * W[sr, sc + 6 * (r0 + Y) + c0 + X]
                  + W[i, W_R + 3 * a + Z] * W[sr, sc + 6 * (r0 + Z) + c0 + X])
            m1 = (W[i, W_R + 3 * a + X] * W[sr, sc + 6 * (r0 + X) + c0 + Y]
                  + W[i, W_R + 3 * a + Y] * W[sr, sc + 6 * (r0 + Y) + c0 + Y]
                  + W[i, W_R + 3 * a + Z] * W[sr, sc + 6 * (r0 + Z) + c0 + Y])
            m2 = (W[i, W_R + 3 * a + X] * W[sr, sc + 6 * (r0 + X) + c0 + Z]
                  + W[i, W_R + 3 * a + Y] * W[sr, sc + 6 * (r0 + Y) + c0 + Z]
                  + W[i, W_R + 3 * a + Z] * W[sr, sc + 6 * (r0 + Z) + c0 + Z])
            for b in range(a if blk != 1 else 0, 3):
                v = (m0 * W[i, W_R + 3 * b + X] + m1 * W[i, W_R + 3 * b + Y]
                     + m2 * W[i, W_R + 3 * b + Z])
                W[tr, tc + 9 * blk + 3 * a + b] = v
                if blk != 1:
                    W[tr, tc + 9 * blk + 3 * b + a] = v
    px, py, pz = W[i, W_P + X], W[i, W_P + Y], W[i, W_P + Z]
    # Y = B' - A' P; (M P)[a, :] = m_a x p with
    # P = [[0, -pz, py], [pz, 0, -px], [-py, px, 0]]
    for a in range(3):
        a0, a1, a2 = (W[tr, tc + RB_A + 3 * a + X], W[tr, tc + RB_A + 3 * a + Y],
                      W[tr, tc + RB_A + 3 * a + Z])
        W[tr, tc + RB_Y + 3 * a + X] = W[tr, tc + RB_B + 3 * a + X] - (a1 * pz - a2 * py)
        W[tr, tc + RB_Y + 3 * a + Y] = W[tr, tc + RB_B + 3 * a + Y] - (a2 * px - a0 * pz)
        W[tr, tc + RB_Y + 3 * a + Z] = W[tr, tc + RB_B + 3 * a + Z] - (a0 * py - a1 * px)
    for a in range(3):
        for b in range(3):
            W[dr, dc + 6 * (LIN + a) + LIN + b] += W[tr, tc + RB_A + 3 * a + b]
            W[dr, dc + 6 * (LIN + a) + ANG + b] += W[tr, tc + RB_Y + 3 * a + b]
            W[dr, dc + 6 * (ANG + b) + LIN + a] += W[tr, tc + RB_Y + 3 * a + b]
    # bottom-right: D' + P Y - B'^T P (symmetric: the upper triangle, mirrored)
    yo = tc + RB_Y
    bo = tc + RB_B
    for a in range(3):
        for b in range(a, 3):
            # (P Y)[a, b] = sum_k P[a, k] Y[k, b]
            if a == 0:
                py_ab = -pz * W[tr, yo + YX + b] + py * W[tr, yo + ZX + b]
            elif a == 1:
                py_ab = pz * W[tr, yo + XX + b] - px * W[tr, yo + ZX + b]
            else:
                py_ab = -py * W[tr, yo + XX + b] + px * W[tr, yo + YX + b]
            # (B'^T P)[a, b] = sum_k B'[k, a] P[k, b]
            if b == 0:
                bp_ab = W[tr, bo + YX + a] * pz - W[tr, bo + ZX + a] * py
            elif b == 1:
                bp_ab = -W[tr, bo + XX + a] * pz + W[tr, bo + ZX + a] * px
            else:
                bp_ab = W[tr, bo + XX + a] * py - W[tr, bo + YX + a] * px
            v = W[tr, tc + RB_D + 3 * a + b] + py_ab - bp_ab
            W[dr, dc + 6 * (ANG + a) + ANG + b] += v
            if b != a:
                W[dr, dc + 6 * (ANG + b) + ANG + a] += v


@jit(inline="always")
def _cross_motion_axis(W, v_at, jt, axis, rate, dest):
    """W[dr, dc:dc+6] = v x (S qdot), v = W[vr, vc:vc+6], for a one-DOF joint
    of axis ``axis`` = (ax, ay, az); ``v_at`` = (vr, vc), ``dest`` = (dr, dc)."""
    vr, vc = v_at
    ax, ay, az = axis
    dr, dc = dest
    v0, v1, v2 = W[vr, vc + LIN + X], W[vr, vc + LIN + Y], W[vr, vc + LIN + Z]
    v3, v4, v5 = W[vr, vc + ANG + X], W[vr, vc + ANG + Y], W[vr, vc + ANG + Z]
    mx, my, mz = ax * rate, ay * rate, az * rate
    if jt == J_REVOLUTE:  # S qd = (0, w a): (v_ang x 0 + v_lin x m, v_ang x m)
        W[dr, dc + LIN + X] = v1 * mz - v2 * my
        W[dr, dc + LIN + Y] = v2 * mx - v0 * mz
        W[dr, dc + LIN + Z] = v0 * my - v1 * mx
        W[dr, dc + ANG + X] = v4 * mz - v5 * my
        W[dr, dc + ANG + Y] = v5 * mx - v3 * mz
        W[dr, dc + ANG + Z] = v3 * my - v4 * mx
    else:  # S qd = (a qd, 0): (v_ang x m, 0)
        W[dr, dc + LIN + X] = v4 * mz - v5 * my
        W[dr, dc + LIN + Y] = v5 * mx - v3 * mz
        W[dr, dc + LIN + Z] = v3 * my - v4 * mx
        W[dr, dc + ANG + X] = 0.0
        W[dr, dc + ANG + Y] = 0.0
        W[dr, dc + ANG + Z] = 0.0


@jit(inline="always")
def _mat6_vec(M, mr, mc, W, xr, xc, dr, dc):
    """W[dr, dc:dc+6] = M[mr, mc:mc+36] (6x6, row-major) W[xr, xc:xc+6]."""
    for a in range(6):
        s = 0.0
        for b in range(6):
            s += M[mr, mc + 6 * a + b] * W[xr, xc + b]
        W[dr, dc + a] = s


@jit(inline="always")
def _cross_force_add(W, vr, vc, fr, fc, dr, dc):
    """W[dr, dc:dc+6] += v x* f, v = W[vr, vc:vc+6], f = W[fr, fc:fc+6]."""
    v0, v1, v2 = W[vr, vc + LIN + X], W[vr, vc + LIN + Y], W[vr, vc + LIN + Z]
    v3, v4, v5 = W[vr, vc + ANG + X], W[vr, vc + ANG + Y], W[vr, vc + ANG + Z]
    f0, f1, f2 = W[fr, fc + LIN + X], W[fr, fc + LIN + Y], W[fr, fc + LIN + Z]
    f3, f4, f5 = W[fr, fc + ANG + X], W[fr, fc + ANG + Y], W[fr, fc + ANG + Z]
    W[dr, dc + LIN + X] += v4 * f2 - v5 * f1
    W[dr, dc + LIN + Y] += v5 * f0 - v3 * f2
    W[dr, dc + LIN + Z] += v3 * f1 - v4 * f0
    W[dr, dc + ANG + X] += v4 * f5 - v5 * f4 + v1 * f2 - v2 * f1
    W[dr, dc + ANG + Y] += v5 * f3 - v3 * f5 + v2 * f0 - v0 * f2
    W[dr, dc + ANG + Z] += v3 * f4 - v4 * f3 + v0 * f1 - v1 * f0


@jit(inline="always")
def _add_axis(jt, ax, ay, az, x, W, r, c):
    """W[r, c:c+6] += S x for a one-DOF joint."""
    if jt == J_REVOLUTE:
        W[r, c + ANG + X] += ax * x
        W[r, c + ANG + Y] += ay * x
        W[r, c + ANG + Z] += az * x
    else:
        W[r, c + LIN + X] += ax * x
        W[r, c + LIN + Y] += ay * x
        W[r, c + LIN + Z] += az * x


@jit(inline="always")
def _axis_dot(jt, ax, ay, az, W, r, c):
    """S^T f, f = W[r, c:c+6], for a one-DOF joint."""
    if jt == J_REVOLUTE:
        return ax * W[r, c + ANG + X] + ay * W[r, c + ANG + Y] + az * W[r, c + ANG + Z]
    return ax * W[r, c + LIN + X] + ay * W[r, c + LIN + Y] + az * W[r, c + LIN + Z]


# ------------------------------------------------------------------ velocities

@jit(nrt=False, forceinline=False)
def _velocities(topo, body, v, W):
    """Body velocities (W_V) after forward_kinematics."""
    nb = topo.shape[0]
    for i in range(nb):
        jt = topo[i, T_JTYPE]
        vi = topo[i, T_VI]
        p = topo[i, T_PARENT]
        if p < 0:
            for k in range(6):
                W[i, W_V + k] = 0.0
        else:
            _motion_to_child(W, i, p, W_V, i, W_V)
        if jt == J_FREE:
            for k in range(6):
                W[i, W_V + k] += v[vi + k]
        else:
            _add_axis(jt, body[i, B_AXIS + X], body[i, B_AXIS + Y], body[i, B_AXIS + Z], v[vi],
                      W, i, W_V)


# ------------------------------------------------------------------------ RNEA

@jit(nrt=False, forceinline=False)
def rnea(topo, body, gravity, q, v, a, W, tau):
    """tau = M(q) a + C(q, v) v + g(q)  (Featherstone's RNEA, Table 5.1)."""
    forward_kinematics(topo, body, q, W)
    nb = topo.shape[0]
    A0 = S_VEC        # the world's acceleration -g (scratch row)
    TMP = S_VEC2
    for k in range(3):
        W[nb, A0 + LIN + k] = -gravity[k]
        W[nb, A0 + ANG + k] = 0.0
    for i in range(nb):
        jt = topo[i, T_JTYPE]
        vi = topo[i, T_VI]
        p = topo[i, T_PARENT]
        ax, ay, az = body[i, B_AXIS + X], body[i, B_AXIS + Y], body[i, B_AXIS + Z]
        if p < 0:
            for k in range(6):
                W[i, W_V + k] = 0.0
            _motion_to_child(W, i, nb, A0, i, W_A)
        else:
            _motion_to_child(W, i, p, W_V, i, W_V)
            _motion_to_child(W, i, p, W_A, i, W_A)
        if jt == J_FREE:
            for k in range(6):
                W[i, W_V + k] += v[vi + k]
                W[i, W_A + k] += a[vi + k]
            # v x (S v) = v x v = 0
        else:
            _cross_motion_axis(W, (i, W_V), jt, (ax, ay, az), v[vi], (nb, TMP))
            _add_axis(jt, ax, ay, az, v[vi], W, i, W_V)
            _add_axis(jt, ax, ay, az, a[vi], W, i, W_A)
            for k in range(6):
                W[i, W_A + k] += W[nb, TMP + k]
        _mat6_vec(body, i, B_I6, W, i, W_A, i, W_F)
        _mat6_vec(body, i, B_I6, W, i, W_V, nb, TMP)
        _cross_force_add(W, i, W_V, nb, TMP, i, W_F)
    for i in range(nb - 1, -1, -1):
        jt = topo[i, T_JTYPE]
        vi = topo[i, T_VI]
        if jt == J_FREE:
            for k in range(6):
                tau[vi + k] = W[i, W_F + k]
        else:
            tau[vi] = _axis_dot(jt, body[i, B_AXIS + X], body[i, B_AXIS + Y], body[i, B_AXIS + Z],
                                W, i, W_F)
        p = topo[i, T_PARENT]
        if p >= 0:
            _force_to_parent_add(W, i, i, W_F, p, W_F)


# ------------------------------------------------------------------------ CRBA
# CRBA in world axes: each subtree's composite inertia is held as its mass,
# centre of mass c and rotational inertia about c, in world axes
# (:data:`COMPOSITE`), so that a child's adds into its parent's without a
# rotation (only the parallel-axis term of the two centres), and an entry of
# H is a dot product of a joint's world axis with the composite momentum of a
# descendant's unit rate, taken about the composite's centre.  Every lever arm
# is a difference of nearby points (a joint and a subtree's centre): about
# the world origin instead (Pinocchio's world convention), the inertia of a
# small link far from the origin is the difference of large numbers, and
# the mass matrix of a servicer 10 m from the origin lost 4 digits
# (2.3e-11 relative against 6.8e-15).

COMPOSITE = Layout("composite inertia", head=(("m", 1), ("c", VEC3), ("ic", SYM3)))
CI_SIZE, CI_M, CI_C, CI_IC = COMPOSITE.constants()


@jit(inline="always")
def _sym_index(a, b):
    """The place of entry (a, b), a <= b, of a symmetric 3x3 matrix (SYM3)."""
    if a == X:
        return SYM_XX + b
    if a == Y:
        return SYM_YY + b - Y
    return SYM_ZZ


@jit(inline="always")
def _origin_from_root(topo, W, i):
    """W[i, W_OREL:] = body i's origin relative to its root's, world axes,
    summed from the root (after forward_kinematics): not the difference of
    two world positions, which carries their rounding (a base 10 m from the
    world origin: 2e-15 m, a tenth of a ppm of a wrist's lever arm)."""
    p = topo[i, T_PARENT]
    for a in range(3):
        if p < 0:
            W[i, W_OREL + a] = 0.0
        else:
            s = W[p, W_OREL + a]
            for k in range(3):
                s += W[p, W_OR + 3 * a + k] * W[i, W_P + k]
            W[i, W_OREL + a] = s


@jit(inline="always")
def _body_composite(body, W, i):
    """W[i, W_IA:W_IA+CI_SIZE] = body i alone: its mass, centre of mass and
    rotational inertia about it, world axes, its centre relative to the
    root's origin (after :func:`_origin_from_root`)."""
    o = W_IA
    W[i, o + CI_M] = body[i, B_MASS]
    for a in range(3):
        s = W[i, W_OREL + a]
        for k in range(3):
            s += W[i, W_OR + 3 * a + k] * body[i, B_COM + k]
        W[i, o + CI_C + a] = s
    # R Ic R^T: row a of T = R Ic, then (T R^T)[a, b] for b >= a
    for a in range(3):
        t0 = (W[i, W_OR + 3 * a + X] * body[i, B_ICOM + XX]
              + W[i, W_OR + 3 * a + Y] * body[i, B_ICOM + YX]
              + W[i, W_OR + 3 * a + Z] * body[i, B_ICOM + ZX])
        t1 = (W[i, W_OR + 3 * a + X] * body[i, B_ICOM + XY]
              + W[i, W_OR + 3 * a + Y] * body[i, B_ICOM + YY]
              + W[i, W_OR + 3 * a + Z] * body[i, B_ICOM + ZY])
        t2 = (W[i, W_OR + 3 * a + X] * body[i, B_ICOM + XZ]
              + W[i, W_OR + 3 * a + Y] * body[i, B_ICOM + YZ]
              + W[i, W_OR + 3 * a + Z] * body[i, B_ICOM + ZZ])
        for b in range(a, 3):
            W[i, o + CI_IC + _sym_index(a, b)] = (t0 * W[i, W_OR + 3 * b + X]
                                                  + t1 * W[i, W_OR + 3 * b + Y]
                                                  + t2 * W[i, W_OR + 3 * b + Z])


@jit(inline="always")
def _composite_add(W, i, p):
    """Parent p's composite += child i's: m = mp + mi, c moves by mi/m of
    d = ci - cp, Ic gains the reduced mass mu = mp mi / m times
    (|d|^2 1 - d d^T)."""
    o = W_IA
    mp = W[p, o + CI_M]
    mi = W[i, o + CI_M]
    m = mp + mi
    if mi <= 0.0:   # a massless child adds its rotational inertia only
        for k in range(SYM3):
            W[p, o + CI_IC + k] += W[i, o + CI_IC + k]
        return
    dx = W[i, o + CI_C + X] - W[p, o + CI_C + X]
    dy = W[i, o + CI_C + Y] - W[p, o + CI_C + Y]
    dz = W[i, o + CI_C + Z] - W[p, o + CI_C + Z]
    f = mi / m
    mu = mp * f
    d = (dx, dy, dz)
    dd = dx * dx + dy * dy + dz * dz
    for a in range(3):
        for b in range(a, 3):
            w = W[i, o + CI_IC + _sym_index(a, b)] - mu * d[a] * d[b]
            if a == b:
                w += mu * dd
            W[p, o + CI_IC + _sym_index(a, b)] += w
    W[p, o + CI_C + X] += f * dx
    W[p, o + CI_C + Y] += f * dy
    W[p, o + CI_C + Z] += f * dz
    W[p, o + CI_M] = m


@jit(inline="always")
def _world_axis(body, W, i):
    """W[i, W_U:W_U+6] = body i's joint axis line in world axes: its
    direction a, then its moment o x a about the root's origin (o: body i's
    origin relative to the root's, after :func:`_origin_from_root`)."""
    for a in range(3):
        W[i, W_U + LIN + a] = (W[i, W_OR + 3 * a + X] * body[i, B_AXIS + X]
                               + W[i, W_OR + 3 * a + Y] * body[i, B_AXIS + Y]
                               + W[i, W_OR + 3 * a + Z] * body[i, B_AXIS + Z])
    ax, ay, az = W[i, W_U + LIN + X], W[i, W_U + LIN + Y], W[i, W_U + LIN + Z]
    ox, oy, oz = W[i, W_OREL + X], W[i, W_OREL + Y], W[i, W_OREL + Z]
    W[i, W_U + ANG + X] = oy * az - oz * ay
    W[i, W_U + ANG + Y] = oz * ax - ox * az
    W[i, W_U + ANG + Z] = ox * ay - oy * ax


@jit(inline="always")
def _momentum_of_rate(topo, W, i):
    """The composite momentum of subtree i at a unit rate of its one-DOF
    joint, about the composite's centre c: (L, K) = (m a x (c - o), Ic a)
    for a revolute joint (axis a through o), (m a, 0) for a prismatic one."""
    o = W_IA
    m = W[i, o + CI_M]
    ax, ay, az = W[i, W_U + X], W[i, W_U + Y], W[i, W_U + Z]
    if topo[i, T_JTYPE] != J_REVOLUTE:
        return (m * ax, m * ay, m * az, 0.0, 0.0, 0.0)
    rx = W[i, o + CI_C + X] - W[i, W_OREL + X]
    ry = W[i, o + CI_C + Y] - W[i, W_OREL + Y]
    rz = W[i, o + CI_C + Z] - W[i, W_OREL + Z]
    ixx, ixy, ixz = W[i, o + CI_IC + SYM_XX], W[i, o + CI_IC + SYM_XY], W[i, o + CI_IC + SYM_XZ]
    iyy, iyz, izz = W[i, o + CI_IC + SYM_YY], W[i, o + CI_IC + SYM_YZ], W[i, o + CI_IC + SYM_ZZ]
    return (m * (ay * rz - az * ry), m * (az * rx - ax * rz), m * (ax * ry - ay * rx),
            ixx * ax + ixy * ay + ixz * az, ixy * ax + iyy * ay + iyz * az,
            ixz * ax + iyz * ay + izz * az)


@jit(inline="always")
def _axis_momentum(W, j, c, a, f):
    """The component along the axis a through body j's origin of the
    momentum f = (L, K) taken about the point c: a . K + L . (a x (c - o_j))
    (a . ((c - o_j) x L) as a triple product with a x r first: for the
    diagonal entry it is m |a x r|^2, without the cancellation of
    |r|^2 - (a . r)^2 when r lies near the axis)."""
    rx = c[X] - W[j, W_OREL + X]
    ry = c[Y] - W[j, W_OREL + Y]
    rz = c[Z] - W[j, W_OREL + Z]
    ax, ay, az = a
    return (ax * f[ANG + X] + ay * f[ANG + Y] + az * f[ANG + Z]
            + f[LIN + X] * (ay * rz - az * ry) + f[LIN + Y] * (az * rx - ax * rz)
            + f[LIN + Z] * (ax * ry - ay * rx))


@jit(inline="always")
def _free_block(W, i, vi, H):
    """H's 6x6 block of body i's free joint: the whole subtree's inertia at
    i's origin o in i's axes, [[m 1, -[hb]x], [[hb]x, Ib]], hb = m R^T d,
    Ib = R^T (Ic + m (|d|^2 1 - d d^T)) R, d = c - o."""
    o = W_IA
    nb = W.shape[0] - 1
    m = W[i, o + CI_M]
    dx = W[i, o + CI_C + X] - W[i, W_OREL + X]
    dy = W[i, o + CI_C + Y] - W[i, W_OREL + Y]
    dz = W[i, o + CI_C + Z] - W[i, W_OREL + Z]
    d = (dx, dy, dz)
    dd = dx * dx + dy * dy + dz * dz
    for a in range(3):   # the inertia about o, world axes, into the scratch row
        for b in range(a, 3):
            v = W[i, o + CI_IC + _sym_index(a, b)] - m * d[a] * d[b]
            if a == b:
                v += m * dd
            W[nb, S_VEC + _sym_index(a, b)] = v
    bx = m * (W[i, W_OR + XX] * dx + W[i, W_OR + YX] * dy + W[i, W_OR + ZX] * dz)
    by = m * (W[i, W_OR + XY] * dx + W[i, W_OR + YY] * dy + W[i, W_OR + ZY] * dz)
    bz = m * (W[i, W_OR + XZ] * dx + W[i, W_OR + YZ] * dy + W[i, W_OR + ZZ] * dz)
    for a in range(3):
        for b in range(3):
            H[vi + LIN + a, vi + LIN + b] = m if a == b else 0.0
    # -[hb]x (linear rows, angular columns) and its transpose
    H[vi + LIN + X, vi + ANG + Y] = bz
    H[vi + LIN + X, vi + ANG + Z] = -by
    H[vi + LIN + Y, vi + ANG + X] = -bz
    H[vi + LIN + Y, vi + ANG + Z] = bx
    H[vi + LIN + Z, vi + ANG + X] = by
    H[vi + LIN + Z, vi + ANG + Y] = -bx
    for a in range(3):
        H[vi + LIN + a, vi + ANG + a] = 0.0
        for b in range(3):
            H[vi + ANG + b, vi + LIN + a] = H[vi + LIN + a, vi + ANG + b]
    # Ib = R^T Io R: (R^T Io)[a, k] = sum_l R[l, a] Io[l, k]
    for a in range(3):
        t0 = (W[i, W_OR + XX + a] * W[nb, S_VEC + _sym_index(X, X)]
              + W[i, W_OR + YX + a] * W[nb, S_VEC + _sym_index(X, Y)]
              + W[i, W_OR + ZX + a] * W[nb, S_VEC + _sym_index(X, Z)])
        t1 = (W[i, W_OR + XX + a] * W[nb, S_VEC + _sym_index(X, Y)]
              + W[i, W_OR + YX + a] * W[nb, S_VEC + _sym_index(Y, Y)]
              + W[i, W_OR + ZX + a] * W[nb, S_VEC + _sym_index(Y, Z)])
        t2 = (W[i, W_OR + XX + a] * W[nb, S_VEC + _sym_index(X, Z)]
              + W[i, W_OR + YX + a] * W[nb, S_VEC + _sym_index(Y, Z)]
              + W[i, W_OR + ZX + a] * W[nb, S_VEC + _sym_index(Z, Z)])
        for b in range(a, 3):
            v = t0 * W[i, W_OR + XX + b] + t1 * W[i, W_OR + YX + b] + t2 * W[i, W_OR + ZX + b]
            H[vi + ANG + a, vi + ANG + b] = v
            H[vi + ANG + b, vi + ANG + a] = v


@jit(nrt=False, forceinline=False)
def crba(topo, body, q, W, H):
    """Joint-space mass matrix H(q) (composite rigid bodies, Table 6.2, in
    world axes about the composites' centres of mass).

    Subtree i's momentum at a unit rate of its joint, (L, K) about its
    centre c, gives the diagonal entry a_i . K + L . (a_i x (c - o_i))
    (without cancellation: :func:`_axis_momentum`); an ancestor j's entry is
    the same momentum's component along j's axis line, a_j . K_0 + L . m_j,
    with K_0 = K + c x L the moment about the root's origin and m_j = o_j x
    a_j the line's moment (Plücker coordinates, positions from the root: a
    base far from the world origin costs no digits).  A free joint is a root:
    its axes pass through the root's origin, m = 0."""
    forward_kinematics(topo, body, q, W)
    nb = topo.shape[0]
    for i in range(nb):
        _origin_from_root(topo, W, i)
        _body_composite(body, W, i)
    for i in range(nb - 1, -1, -1):
        p = topo[i, T_PARENT]
        if p >= 0:
            _composite_add(W, i, p)
    H[:, :] = 0.0
    for i in range(nb):
        vi = topo[i, T_VI]
        if topo[i, T_JTYPE] == J_FREE:
            _free_block(W, i, vi, H)
            continue
        _world_axis(body, W, i)
        a = (W[i, W_U + LIN + X], W[i, W_U + LIN + Y], W[i, W_U + LIN + Z])
        f = _momentum_of_rate(topo, W, i)
        c = (W[i, W_IA + CI_C + X], W[i, W_IA + CI_C + Y], W[i, W_IA + CI_C + Z])
        lx, ly, lz = f[LIN + X], f[LIN + Y], f[LIN + Z]
        kx = f[ANG + X] + c[Y] * lz - c[Z] * ly     # K_0 = K + c x L
        ky = f[ANG + Y] + c[Z] * lx - c[X] * lz
        kz = f[ANG + Z] + c[X] * ly - c[Y] * lx
        if topo[i, T_JTYPE] == J_REVOLUTE:
            H[vi, vi] = _axis_momentum(W, i, c, a, f)
        else:                  # a_i . L
            H[vi, vi] = a[X] * lx + a[Y] * ly + a[Z] * lz
        j = topo[i, T_PARENT]
        while j >= 0:
            vj = topo[j, T_VI]
            jt = topo[j, T_JTYPE]
            if jt == J_FREE:
                # linear unit rates (R e_k): R^T L; angular (R e_k through the origin)
                for k in range(3):
                    ux, uy, uz = W[j, W_OR + XX + k], W[j, W_OR + YX + k], W[j, W_OR + ZX + k]
                    h = ux * lx + uy * ly + uz * lz
                    H[vj + LIN + k, vi] = h
                    H[vi, vj + LIN + k] = h
                    h = ux * kx + uy * ky + uz * kz
                    H[vj + ANG + k, vi] = h
                    H[vi, vj + ANG + k] = h
            else:
                h = W[j, W_U + LIN + X] * lx + W[j, W_U + LIN + Y] * ly + W[j, W_U + LIN + Z] * lz
                if jt == J_REVOLUTE:   # a_j . K_0 + L . m_j; a prismatic one: a_j . L
                    h = (W[j, W_U + LIN + X] * kx + W[j, W_U + LIN + Y] * ky
                         + W[j, W_U + LIN + Z] * kz + W[j, W_U + ANG + X] * lx
                         + W[j, W_U + ANG + Y] * ly + W[j, W_U + ANG + Z] * lz)
                H[vj, vi] = h
                H[vi, vj] = h
            j = topo[j, T_PARENT]


# ------------------------------------------------------------------------- ABA

@jit(inline="always")
def _chol6_solve(W, a_at, b_at, l_at, x_at):
    """Solve the SPD 6x6 system A x = b (Cholesky), A = W[ar, ac:ac+36],
    b = W[br, bc:bc+6], x into W[dr, dc:dc+6], the factor into W[lr, lc:lc+36]
    (the (row, column) addresses ``a_at`` = (ar, ac), ``b_at`` = (br, bc),
    ``l_at`` = (lr, lc), ``x_at`` = (dr, dc))."""
    ar, ac = a_at
    br, bc = b_at
    lr, lc = l_at
    dr, dc = x_at
    for j in range(6):
        d = W[ar, ac + 6 * j + j]
        for k in range(j):
            d -= W[lr, lc + 6 * j + k] * W[lr, lc + 6 * j + k]
        if d <= 0.0:
            for i in range(6):
                W[dr, dc + i] = np.nan
            return
        W[lr, lc + 6 * j + j] = math.sqrt(d)
        for i in range(j + 1, 6):
            s = W[ar, ac + 6 * i + j]
            for k in range(j):
                s -= W[lr, lc + 6 * i + k] * W[lr, lc + 6 * j + k]
            W[lr, lc + 6 * i + j] = s / W[lr, lc + 6 * j + j]
    for i in range(6):
        s = W[br, bc + i]
        for k in range(i):
            s -= W[lr, lc + 6 * i + k] * W[dr, dc + k]
        W[dr, dc + i] = s / W[lr, lc + 6 * i + i]
    for i in range(5, -1, -1):
        s = W[dr, dc + i]
        for k in range(i + 1, 6):
            s -= W[lr, lc + 6 * k + i] * W[dr, dc + k]
        W[dr, dc + i] = s / W[lr, lc + 6 * i + i]


@jit(nrt=False, forceinline=False)
def aba(topo, body, gravity, q, v, tau, W, qdd):
    """Forward dynamics: qdd with M qdd + C v + g = tau (Table 7.1), O(n).

    A free root's 6 entries of ``tau`` are a wrench on the base in its own
    frame (zero for a free-floating base); its 6x6 articulated inertia is
    solved by Cholesky.

    It needs the bodies' poses in their parents only: of the world poses
    (W_OR, W_OP) it sets the root's alone.
    """
    _aba_at(topo, body, gravity, (q, 0), (v, 0), tau, W, (qdd, 0))


@jit(nrt=False, forceinline=False)
def _aba_at(topo, body, gravity, q_at, v_at, tau, W, qdd_at):
    """:func:`aba` on q = q[qo:], v = v[vo:], into qdd[do:] (offsets: no
    slices), given as the addresses ``q_at`` = (q, qo), ``v_at`` = (v, vo),
    ``qdd_at`` = (qdd, do)."""
    q, qo = q_at
    v, vo = v_at
    qdd, do = qdd_at
    nb = topo.shape[0]
    TMP = S_VEC
    # pass 1: poses, velocities, velocity products c_i (in W_A), I^A = I,
    # p^A = v x* I v
    for i in range(nb):
        jt = topo[i, T_JTYPE]
        vi = topo[i, T_VI]
        p = topo[i, T_PARENT]
        _local_pose(topo, body, q, qo, W, i)
        if p < 0:
            _world_pose(topo, W, i)
        ax, ay, az = body[i, B_AXIS + X], body[i, B_AXIS + Y], body[i, B_AXIS + Z]
        if p < 0:
            for k in range(6):
                W[i, W_V + k] = 0.0
        else:
            _motion_to_child(W, i, p, W_V, i, W_V)
        if jt == J_FREE:
            for k in range(6):
                W[i, W_V + k] += v[vo + vi + k]
                W[i, W_A + k] = 0.0
        else:
            _cross_motion_axis(W, (i, W_V), jt, (ax, ay, az), v[vo + vi], (i, W_A))
            _add_axis(jt, ax, ay, az, v[vo + vi], W, i, W_V)
        for k in range(36):
            W[i, W_IA + k] = body[i, B_I6 + k]
        _mat6_vec(body, i, B_I6, W, i, W_V, nb, TMP)
        for k in range(6):
            W[i, W_F + k] = 0.0
        _cross_force_add(W, i, W_V, nb, TMP, i, W_F)
    # pass 2: articulated inertias, leaves to root
    M1 = S_M1
    T = S_M2
    PA = S_VEC2
    for i in range(nb - 1, -1, -1):
        jt = topo[i, T_JTYPE]
        p = topo[i, T_PARENT]
        if jt == J_FREE:
            continue  # the root: solved in pass 3
        vi = topo[i, T_VI]
        ax, ay, az = body[i, B_AXIS + X], body[i, B_AXIS + Y], body[i, B_AXIS + Z]
        for r in range(6):
            if jt == J_REVOLUTE:
                W[i, W_U + r] = (W[i, W_IA + 6 * r + ANG + X] * ax
                                 + W[i, W_IA + 6 * r + ANG + Y] * ay
                                 + W[i, W_IA + 6 * r + ANG + Z] * az)
            else:
                W[i, W_U + r] = (W[i, W_IA + 6 * r + LIN + X] * ax
                                 + W[i, W_IA + 6 * r + LIN + Y] * ay
                                 + W[i, W_IA + 6 * r + LIN + Z] * az)
        inv_d = 1.0 / _axis_dot(jt, ax, ay, az, W, i, W_U)
        W[i, W_D] = inv_d
        u = tau[vi] - _axis_dot(jt, ax, ay, az, W, i, W_F)
        W[i, W_UU] = u
        if p >= 0:
            for r in range(6):   # I^A - U U^T / D, symmetric
                ur = W[i, W_U + r] * inv_d
                for s in range(r, 6):
                    m = W[i, W_IA + 6 * r + s] - ur * W[i, W_U + s]
                    W[nb, M1 + 6 * r + s] = m
                    W[nb, M1 + 6 * s + r] = m
            _mat6_vec(W, nb, M1, W, i, W_A, nb, PA)
            ud = u * inv_d
            for r in range(6):
                W[nb, PA + r] += W[i, W_F + r] + W[i, W_U + r] * ud
            _inertia_to_parent_add(W, i, nb, M1, p, W_IA, nb, T)
            _force_to_parent_add(W, i, nb, PA, p, W_F)
    # pass 3: accelerations, root to leaves
    A0 = S_VEC
    for i in range(nb):
        jt = topo[i, T_JTYPE]
        vi = topo[i, T_VI]
        p = topo[i, T_PARENT]
        # W_A holds c_i; becomes a_i
        if p < 0:
            for k in range(3):
                W[nb, A0 + LIN + k] = -gravity[k]
                W[nb, A0 + ANG + k] = 0.0
            _motion_to_child(W, i, nb, A0, nb, PA)
        else:
            _motion_to_child(W, i, p, W_A, nb, PA)
        if jt == J_FREE:
            # I^A (a' + qdd) = tau - p^A, a' = X a_world  =>  a = I^A^-1 (tau - p^A)
            for k in range(6):
                W[nb, M1 + k] = tau[vi + k] - W[i, W_F + k]
            _chol6_solve(W, (i, W_IA), (nb, M1), (nb, T), (i, W_A))
            for k in range(6):
                qdd[do + vi + k] = W[i, W_A + k] - W[nb, PA + k]
        else:
            ax, ay, az = body[i, B_AXIS + X], body[i, B_AXIS + Y], body[i, B_AXIS + Z]
            for k in range(6):
                W[i, W_A + k] += W[nb, PA + k]
            s = 0.0
            for k in range(6):
                s += W[i, W_U + k] * W[i, W_A + k]
            x = (W[i, W_UU] - s) * W[i, W_D]
            qdd[do + vi] = x
            _add_axis(jt, ax, ay, az, x, W, i, W_A)


# ---------------------------------------------------- energy, momentum, frames

@jit
def energy(topo, body, gravity, q, v, W):
    """(kinetic, potential) energy; the potential is -sum m g . c (world)."""
    forward_kinematics(topo, body, q, W)
    _velocities(topo, body, v, W)
    nb = topo.shape[0]
    ke = 0.0
    pe = 0.0
    for i in range(nb):
        _mat6_vec(body, i, B_I6, W, i, W_V, nb, S_VEC)
        for k in range(6):
            ke += 0.5 * W[i, W_V + k] * W[nb, S_VEC + k]
        m = body[i, B_MASS]
        for a in range(3):
            c = W[i, W_OP + a]
            for k in range(3):
                c += W[i, W_OR + 3 * a + k] * body[i, B_COM + k]
            pe -= m * gravity[a] * c
    return ke, pe


@jit
def momentum(topo, body, q, v, W, out):
    """Linear and angular momentum (world frame, about the world origin): out (6,)."""
    forward_kinematics(topo, body, q, W)
    _velocities(topo, body, v, W)
    nb = topo.shape[0]
    for k in range(6):
        out[k] = 0.0
    for i in range(nb):
        _mat6_vec(body, i, B_I6, W, i, W_V, nb, S_VEC)   # h, body frame
        for a in range(3):
            fl = 0.0
            fa = 0.0
            for k in range(3):
                fl += W[i, W_OR + 3 * a + k] * W[nb, S_VEC + LIN + k]
                fa += W[i, W_OR + 3 * a + k] * W[nb, S_VEC + ANG + k]
            W[nb, S_VEC2 + a] = fl
            out[LIN + a] += fl
            out[ANG + a] += fa
        ox, oy, oz = W[i, W_OP + X], W[i, W_OP + Y], W[i, W_OP + Z]
        fx, fy, fz = W[nb, S_VEC2 + X], W[nb, S_VEC2 + Y], W[nb, S_VEC2 + Z]
        out[ANG + X] += oy * fz - oz * fy
        out[ANG + Y] += oz * fx - ox * fz
        out[ANG + Z] += ox * fy - oy * fx


# a point's position and linear velocity in the world (point_motion's output)
POINT_MOTION = Layout("point motion", head=(("position", VEC3), ("velocity", VEC3)))
_, PM_POS, PM_VEL = POINT_MOTION.constants()


@jit(nrt=False, forceinline=False)
def point_motion(topo, body, q, v, W, bi, point, out):
    """World position and linear velocity of a point fixed in body ``bi`` (body
    coordinates ``point``) at the state (q, v), into ``out`` (POINT_MOTION):
    forward kinematics and the body velocities, allocation free."""
    forward_kinematics(topo, body, q, W)
    _velocities(topo, body, v, W)
    px, py, pz = point[X], point[Y], point[Z]
    # the point's velocity in the body frame: v + w x p
    wx, wy, wz = W[bi, W_V + ANG + X], W[bi, W_V + ANG + Y], W[bi, W_V + ANG + Z]
    ux = W[bi, W_V + LIN + X] + wy * pz - wz * py
    uy = W[bi, W_V + LIN + Y] + wz * px - wx * pz
    uz = W[bi, W_V + LIN + Z] + wx * py - wy * px
    for a in range(VEC3):
        r0 = W[bi, W_OR + 3 * a + X]
        r1 = W[bi, W_OR + 3 * a + Y]
        r2 = W[bi, W_OR + 3 * a + Z]
        out[PM_POS + a] = W[bi, W_OP + a] + r0 * px + r1 * py + r2 * pz
        out[PM_VEL + a] = r0 * ux + r1 * uy + r2 * uz


@jit(nrt=False, forceinline=False)
def point_jacobian(topo, body, q, W, bi, point, J):
    """Jacobian (6, nv) of a point fixed in body ``bi`` (body coordinates):
    rows are the point's linear velocity and the body's angular velocity, in
    world axes.  Needs nothing but ``q``."""
    forward_kinematics(topo, body, q, W)
    J[:, :] = 0.0
    if bi < 0:
        return
    px, py, pz = W[bi, W_OP + X], W[bi, W_OP + Y], W[bi, W_OP + Z]
    for k in range(3):
        px += W[bi, W_OR + XX + k] * point[k]
        py += W[bi, W_OR + YX + k] * point[k]
        pz += W[bi, W_OR + ZX + k] * point[k]
    j = bi
    while j >= 0:
        vj = topo[j, T_VI]
        # the point's offset from body j's origin
        rx, ry, rz = px - W[j, W_OP + X], py - W[j, W_OP + Y], pz - W[j, W_OP + Z]
        if topo[j, T_JTYPE] == J_FREE:
            for c in range(3):   # the body-frame unit rates: world axes R e_c
                ux, uy, uz = W[j, W_OR + XX + c], W[j, W_OR + YX + c], W[j, W_OR + ZX + c]
                J[LIN + X, vj + LIN + c] = ux
                J[LIN + Y, vj + LIN + c] = uy
                J[LIN + Z, vj + LIN + c] = uz
                J[LIN + X, vj + ANG + c] = uy * rz - uz * ry
                J[LIN + Y, vj + ANG + c] = uz * rx - ux * rz
                J[LIN + Z, vj + ANG + c] = ux * ry - uy * rx
                J[ANG + X, vj + ANG + c] = ux
                J[ANG + Y, vj + ANG + c] = uy
                J[ANG + Z, vj + ANG + c] = uz
        else:
            ax = (W[j, W_OR + XX] * body[j, B_AXIS + X] + W[j, W_OR + XY] * body[j, B_AXIS + Y]
                  + W[j, W_OR + XZ] * body[j, B_AXIS + Z])
            ay = (W[j, W_OR + YX] * body[j, B_AXIS + X] + W[j, W_OR + YY] * body[j, B_AXIS + Y]
                  + W[j, W_OR + YZ] * body[j, B_AXIS + Z])
            az = (W[j, W_OR + ZX] * body[j, B_AXIS + X] + W[j, W_OR + ZY] * body[j, B_AXIS + Y]
                  + W[j, W_OR + ZZ] * body[j, B_AXIS + Z])
            if topo[j, T_JTYPE] == J_REVOLUTE:   # (a x r, a)
                J[LIN + X, vj] = ay * rz - az * ry
                J[LIN + Y, vj] = az * rx - ax * rz
                J[LIN + Z, vj] = ax * ry - ay * rx
                J[ANG + X, vj] = ax
                J[ANG + Y, vj] = ay
                J[ANG + Z, vj] = az
            else:                                # (a, 0)
                J[LIN + X, vj] = ax
                J[LIN + Y, vj] = ay
                J[LIN + Z, vj] = az
        j = topo[j, T_PARENT]


# ----------------------------------------------------------------- integration

@jit(inline="always")
def _quat_exp_mul(q, i, wx, wy, wz, out, j):
    """out[j:j+4] = q[i:i+4] * exp(w) (body-frame increment), (x, y, z, w) order."""
    th = math.sqrt(wx * wx + wy * wy + wz * wz)
    if th < 1e-8:
        s = 0.5 * (1.0 - th * th / 24.0)
        c = 1.0 - th * th / 8.0
    else:
        s = math.sin(0.5 * th) / th
        c = math.cos(0.5 * th)
    bx, by, bz, bw = s * wx, s * wy, s * wz, c
    ax, ay, az, aw = q[i], q[i + 1], q[i + 2], q[i + 3]
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    w = aw * bw - ax * bx - ay * by - az * bz
    n = math.sqrt(x * x + y * y + z * z + w * w)   # 1 to rounding
    out[j] = x / n
    out[j + 1] = y / n
    out[j + 2] = z / n
    out[j + 3] = w / n


@jit(inline="always")
def _dexp_inv(tx, ty, tz, wx, wy, wz):
    """J_r(theta)^-1 w: the rate of the rotation vector theta of R = R0 exp(theta)
    whose body angular velocity is w."""
    th2 = tx * tx + ty * ty + tz * tz
    if th2 < 1e-10:
        k = 1.0 / 12.0 + th2 / 720.0
    else:
        th = math.sqrt(th2)
        k = (1.0 - 0.5 * th * math.sin(th) / (1.0 - math.cos(th))) / th2
    # J_r^-1 = I + 1/2 [t]x + k [t]x^2
    cx = ty * wz - tz * wy
    cy = tz * wx - tx * wz
    cz = tx * wy - ty * wx
    ccx = ty * cz - tz * cy
    ccy = tz * cx - tx * cz
    ccz = tx * cy - ty * cx
    return (wx + 0.5 * cx + k * ccx, wy + 0.5 * cy + k * ccy, wz + 0.5 * cz + k * ccz)


@jit
def rk4_scratch_size(nq, nv):
    return 11 * nv + nq


@jit(inline="always")
def _chart_to_q(free, q0, sc, yo, nq, nv, qo):
    """sc[qo:qo+nq] = the configuration at the chart point y = sc[yo:yo+nv]
    (free base: (p, theta, joints))."""
    if free:
        for k in range(3):
            sc[qo + k] = sc[yo + k]
        _quat_exp_mul(q0, 3, sc[yo + 3], sc[yo + 4], sc[yo + 5], sc, qo + 3)
        for k in range(6, nv):
            sc[qo + k + 1] = sc[yo + k]
    else:
        for k in range(nq):
            sc[qo + k] = sc[yo + k]


@jit(inline="always")
def _chart_rates(free, body_W, sc, yo, vo, nv, oo):
    """sc[oo:oo+nv] = dy/dt at the chart point y = sc[yo:] with velocity
    v = sc[vo:]; body_W holds the base rotation (row 0 of the workspace after
    ABA)."""
    if free:
        v0, v1, v2 = sc[vo], sc[vo + 1], sc[vo + 2]
        for a in range(3):   # p' = R v_lin (world)
            sc[oo + a] = (body_W[ROOT, W_OR + 3 * a + X] * v0
                          + body_W[ROOT, W_OR + 3 * a + Y] * v1
                          + body_W[ROOT, W_OR + 3 * a + Z] * v2)
        sc[oo + 3], sc[oo + 4], sc[oo + 5] = _dexp_inv(sc[yo + 3], sc[yo + 4], sc[yo + 5],
                                                       sc[vo + 3], sc[vo + 4], sc[vo + 5])
        for k in range(6, nv):
            sc[oo + k] = sc[vo + k]
    else:
        for k in range(nv):
            sc[oo + k] = sc[vo + k]


@jit(nrt=False, forceinline=False)
def rk4_step(topo, body, gravity, state, taus, dt, work):
    """One classical RK4 step of ``state`` = (q, v), in place, under the
    generalized forces ``taus`` = (tau0, tau_half, tau1) at the stage times t,
    t + dt/2 and t + dt (a held torque plus a time-varying disturbance);
    ``work`` = (W, scratch), the workspace and :func:`rk4_scratch_size` floats.

    A free base is integrated on its manifold (Munthe-Kaas): RK4 runs on the
    chart q = q0 * exp(theta) around the step's start, with the rate of theta
    from the inverse right Jacobian of SO(3), so the quaternion stays unit by
    construction and the method keeps order 4; the base position is a plain
    vector (p' = R v).
    """
    q, v = state
    tau0, tau_half, tau1 = taus
    W, scratch = work
    nq = q.shape[0]
    nv = v.shape[0]
    free = topo[ROOT, T_JTYPE] == J_FREE
    sc = scratch
    YK, VK, KY, KV, QK = _rk4_offsets(nv)
    _chart_start(free, q, sc, nq, nv)
    for s in range(4):
        _stage_point(sc, v, s, dt, nv)
        _chart_to_q(free, q, sc, YK, nq, nv, QK)
        if s == 0:
            _aba_at(topo, body, gravity, (sc, QK), (sc, VK), tau0, W, (sc, KV))
        elif s < 3:
            _aba_at(topo, body, gravity, (sc, QK), (sc, VK), tau_half, W, (sc, KV + s * nv))
        else:
            _aba_at(topo, body, gravity, (sc, QK), (sc, VK), tau1, W, (sc, KV + s * nv))
        _chart_rates(free, W, sc, YK, VK, nv, KY + s * nv)
    _rk4_finish(free, q, v, sc, dt, nq, nv)


@jit(inline="always")
def _rk4_offsets(nv):
    """Where :func:`rk4_step`'s scratch keeps its parts: the chart point at the
    step's start at 0, then (YK) the stage's chart point, (VK) its velocity,
    (KY) 4 stages of dy/dt, (KV) 4 stages of dv/dt, (QK) the stage's
    configuration."""
    return nv, 2 * nv, 3 * nv, 7 * nv, 11 * nv


@jit(inline="always")
def _chart_start(free, q, sc, nq, nv):
    """The chart point at the step's start (scratch 0..nv): a free base's
    position and theta = 0, then the joints; else q itself."""
    if free:
        for k in range(3):
            sc[k] = q[k]
            sc[3 + k] = 0.0
        for k in range(6, nv):
            sc[k] = q[k + 1]
    else:
        for k in range(nq):
            sc[k] = q[k]


@jit(inline="always")
def _stage_point(sc, v, s, dt, nv):
    """RK4 stage ``s``'s chart point and velocity from the previous stage's rates."""
    YK, VK, KY, KV, _ = _rk4_offsets(nv)
    h = 0.0 if s == 0 else (0.5 * dt if s < 3 else dt)
    for k in range(nv):
        if s > 0:
            sc[YK + k] = sc[k] + h * sc[KY + (s - 1) * nv + k]
            sc[VK + k] = v[k] + h * sc[KV + (s - 1) * nv + k]
        else:
            sc[YK + k] = sc[k]
            sc[VK + k] = v[k]


@jit(inline="always")
def _rk4_finish(free, q, v, sc, dt, nq, nv):
    """The four stages' weighted rates onto the chart point and the velocity,
    and the chart point back to q, in place."""
    YK, _, KY, KV, QK = _rk4_offsets(nv)
    for k in range(nv):
        sc[YK + k] = sc[k] + dt / 6.0 * (sc[KY + k] + 2.0 * sc[KY + nv + k]
                                         + 2.0 * sc[KY + 2 * nv + k] + sc[KY + 3 * nv + k])
        v[k] += dt / 6.0 * (sc[KV + k] + 2.0 * sc[KV + nv + k] + 2.0 * sc[KV + 2 * nv + k]
                            + sc[KV + 3 * nv + k])
    _chart_to_q(free, q, sc, YK, nq, nv, QK)
    for k in range(nq):
        q[k] = sc[QK + k]


# ------------------------------------------- the controller's joint-space model

@jit
def model_scratch_size(nv):
    return nv * nv + 4 * nv + 36 + 6 * nv


@jit(inline="always")
def _equal(a, b, n):
    """a[:n] == b[:n] entry by entry (vr = qd: CTC's model torque, one pass)."""
    for k in range(n):
        if a[k] != b[k]:
            return False
    return True


@jit(inline="always")
def _base_following_bias(rnea_fn, tree, q, w, X, W, buffers):
    """b = the full velocity product (no gravity) of the motion with joint
    rates w and the base at zero momentum (base velocity -X w, X = Hbb^-1 Hbm,
    (nb, n)); ``tree`` = (topo, body, zero gravity), ``buffers`` = (vfull,
    zacc, b)."""
    topo, body, zero_g = tree
    vfull, zacc, b = buffers
    nb = X.shape[0]
    nv = vfull.shape[0]
    n = nv - nb
    for k in range(nb):
        s = 0.0
        for j in range(n):
            s -= X[k, j] * w[j]
        vfull[k] = s
    for j in range(n):
        vfull[nb + j] = w[j]
    for k in range(nv):
        zacc[k] = 0.0
    rnea_fn(topo, body, zero_g, q, vfull, zacc, W, b)


def model_torque_on(rnea_fn, crba_fn):
    """The joint-space model torque (:func:`model_torque`'s contract) on the
    algorithms ``rnea_fn`` and ``crba_fn`` (this module's, or
    :mod:`spacearm.models.planar`'s), inlined into its caller."""

    @jit(inline="always")
    def torque(topo, body, gravity, nb, state, motion, work, out):
        """out = M(q) a + C(q, qd) vr + G(q): the torque a model-based law asks of
        its joint-space model (CTC: vr = qd; SMC: a, vr the sliding reference),
        with ``state`` = (q, qd), ``motion`` = (a, vr), ``work`` = (W, scratch)
        (:func:`model_scratch_size` floats).

        ``nb`` = 0: the tree's own joint space (fixed base), with gravity.
        ``nb`` = 3 or 6: Umetani and Yoshida's generalized inertia H*(q) and its
        Christoffel matrix C*, at zero momentum, no gravity.

        C is the Christoffel matrix, so C(q, qd) vr is the symmetric bilinear
        form Gamma(vr, qd) of the velocity product c(w) = C(q, w) w, recovered
        by polarisation: Gamma(u, w) = c((u + w) / 2) - c((u - w) / 2).  O(n)
        for a fixed base (two RNEA passes); a floating base adds a CRBA.
        ``q`` is the full configuration (its base part does not matter: H* and
        C* are invariant to the base pose).
        """
        q, qd = state
        a, vr = motion
        W, scratch = work
        nv = q.shape[0] if nb == 0 else (q.shape[0] - 1 if nb == 6 else q.shape[0])
        n = nv - nb
        vfull = scratch[nv * nv:nv * nv + nv]
        zacc = scratch[nv * nv + nv:nv * nv + 2 * nv]
        b = scratch[nv * nv + 2 * nv:nv * nv + 3 * nv]
        L = scratch[nv * nv + 4 * nv:nv * nv + 4 * nv + 36]
        zero_g = L[0:VEC3]
        if nb == 0:   # (the views of the floating case are made below only: a
            #           reshape costs as much as a small RNEA pass)
            for k in range(nv):
                vfull[k] = 0.5 * (vr[k] + qd[k])
            rnea_fn(topo, body, gravity, q, vfull, a, W, out)
            if not _equal(vr, qd, nv):
                for k in range(3):
                    zero_g[k] = 0.0
                for k in range(nv):
                    vfull[k] = 0.5 * (vr[k] - qd[k])
                    zacc[k] = 0.0
                rnea_fn(topo, body, zero_g, q, vfull, zacc, W, b)
                for k in range(nv):
                    out[k] -= b[k]
            return
        H = view(scratch[0:nv * nv], (nv, nv))
        u = scratch[nv * nv + 3 * nv:nv * nv + 4 * nv]
        X = view(scratch[nv * nv + 4 * nv + 36:nv * nv + 4 * nv + 36 + 6 * nv][:nb * n],
                 (nb, n))
        crba_fn(topo, body, q, W, H)
        # X = Hbb^-1 Hbm, column by column (Cholesky of the base block)
        for j in range(nb):
            d = H[j, j]
            for k in range(j):
                d -= L[6 * j + k] * L[6 * j + k]
            L[6 * j + j] = math.sqrt(d) if d > 0.0 else np.nan
            for i in range(j + 1, nb):
                s = H[i, j]
                for k in range(j):
                    s -= L[6 * i + k] * L[6 * j + k]
                L[6 * i + j] = s / L[6 * j + j]
        for c in range(n):
            for i in range(nb):
                s = H[i, nb + c]
                for k in range(i):
                    s -= L[6 * i + k] * X[k, c]
                X[i, c] = s / L[6 * i + i]
            for i in range(nb - 1, -1, -1):
                s = X[i, c]
                for k in range(i + 1, nb):
                    s -= L[6 * k + i] * X[k, c]
                X[i, c] = s / L[6 * i + i]
        # H* a = Hmm a - Hbm^T X a
        for k in range(nb):
            s = 0.0
            for j in range(n):
                s += X[k, j] * a[j]
            u[k] = s
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += H[nb + i, nb + j] * a[j]
            for k in range(nb):
                s -= H[k, nb + i] * u[k]
            out[i] = s
        for k in range(3):
            zero_g[k] = 0.0
        # C* vr = c*((vr + qd) / 2) - c*((vr - qd) / 2), c* = b_m - X^T b_b
        # (vr = qd, as CTC's: the second term is c*(0) = 0, its pass skipped, as
        # the fixed base's above)
        same = _equal(vr, qd, n)
        w = u   # reuse
        for sign in (1.0, -1.0):
            if sign < 0.0 and same:
                break
            for j in range(n):
                w[j] = 0.5 * (vr[j] + sign * qd[j])
            _base_following_bias(rnea_fn, (topo, body, zero_g), q, w, X, W, (vfull, zacc, b))
            for j in range(n):
                s = b[nb + j]
                for k in range(nb):
                    s -= X[k, j] * b[k]
                out[j] += sign * s

    return torque


_model_torque = model_torque_on(rnea, crba)


@jit(nrt=False, forceinline=False)
def model_torque(topo, body, gravity, nb, state, motion, work, out):
    """out = M(q) a + C(q, qd) vr + G(q), or H* a + C* vr on a floating base
    (``state`` = (q, qd), ``motion`` = (a, vr), ``work`` = (W, scratch); see
    :func:`model_torque_on`), by this module's algorithms."""
    _model_torque(topo, body, gravity, nb, state, motion, work, out)
