"""Compiled rigid-body algorithms for kinematic trees (Featherstone, numba).

A tree is two arrays with named layouts, built by :mod:`spacearm.models.urdf`:

* ``topo`` (nb, TOPO_SIZE) int: parent body (-1: the world), joint type, index
  of the joint's first coordinate in ``q`` and in ``v``;
* ``body`` (nb, BODY_SIZE) float: joint axis, the joint's placement in the
  parent (rotation, translation), mass, centre of mass, rotational inertia
  about the centre of mass, and the 6x6 spatial inertia about the body origin.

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
:func:`make_workspace` (the last row is scratch) and allocates nothing.

References
----------
Featherstone, R. (2008). Rigid Body Dynamics Algorithms. Springer. (RNEA
Table 5.1, CRBA Table 6.2, ABA Table 7.1.)
Carpentier, J. et al. (2019). The Pinocchio C++ library. IEEE/SICE SII.
"""

from __future__ import annotations

import math

import numpy as np

from spacearm._jit import jit

# ---- joint types
J_REVOLUTE = 0
J_PRISMATIC = 1
J_FREE = 2

# ---- topo columns
T_PARENT = 0
T_JTYPE = 1
T_QI = 2   # first coordinate in q
T_VI = 3   # first coordinate in v
TOPO_SIZE = 4

# ---- body columns
B_AXIS = 0     # joint axis (3), unit, in the joint (child) frame
B_ROT = 3      # R_t: joint placement rotation in the parent (9, row-major)
B_POS = 12     # p_t: joint placement translation in the parent (3)
B_MASS = 15
B_COM = 16     # centre of mass in the body frame (3)
B_ICOM = 19    # rotational inertia about the centre of mass (9)
B_I6 = 28      # spatial inertia about the body origin (36, row-major)
BODY_SIZE = 64

# ---- workspace columns (one row per body, one scratch row)
W_R = 0        # rotation of the body in its parent (9)
W_P = 9        # translation of the body in its parent (3)
W_OR = 12      # rotation in the world (9)
W_OP = 21      # origin in the world (3)
W_V = 24       # spatial velocity (6), body frame
W_A = 30       # spatial acceleration (6), or the velocity product c (ABA)
W_F = 36       # spatial force (6); p^A in ABA
W_IA = 42      # spatial inertia (36): composite (CRBA) or articulated (ABA)
W_U = 78       # U = I^A S (6) of a one-DOF joint
W_D = 84       # D = S^T U of a one-DOF joint (spatial.aba keeps 1 / D here)
W_UU = 85      # u = tau - S^T p^A
W_SIZE = 86
# scratch row (last): two 6x6 matrices and vectors
S_M1 = 0
S_M2 = 36
S_VEC = 72     # two 6-vectors
S_L = 48       # Cholesky factor (36), overlaps nothing used with it


def make_workspace(nb: int) -> np.ndarray:
    return np.zeros((nb + 1, W_SIZE))


# ----------------------------------------------------------------- kinematics

@jit(inline="always")
def _axis_rotation(ax, ay, az, th):
    c = math.cos(th)
    s = math.sin(th)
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
        r = _axis_rotation(body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2], q[qi])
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
    vx = W[sr, sc] + W[sr, sc + 4] * W[i, W_P + 2] - W[sr, sc + 5] * W[i, W_P + 1]
    vy = W[sr, sc + 1] + W[sr, sc + 5] * W[i, W_P + 0] - W[sr, sc + 3] * W[i, W_P + 2]
    vz = W[sr, sc + 2] + W[sr, sc + 3] * W[i, W_P + 1] - W[sr, sc + 4] * W[i, W_P + 0]
    wx, wy, wz = W[sr, sc + 3], W[sr, sc + 4], W[sr, sc + 5]
    for a in range(3):
        W[dr, dc + a] = W[i, W_R + a] * vx + W[i, W_R + 3 + a] * vy + W[i, W_R + 6 + a] * vz
        W[dr, dc + 3 + a] = (W[i, W_R + a] * wx + W[i, W_R + 3 + a] * wy
                             + W[i, W_R + 6 + a] * wz)


@jit(inline="always")
def _force_to_parent_add(W, i, sr, sc, dr, dc):
    """W[dr, dc:dc+6] += the force W[sr, sc:sc+6] (body i's frame) in the
    parent frame."""
    s0, s1, s2 = W[sr, sc], W[sr, sc + 1], W[sr, sc + 2]
    s3, s4, s5 = W[sr, sc + 3], W[sr, sc + 4], W[sr, sc + 5]
    fx = W[i, W_R + 0] * s0 + W[i, W_R + 1] * s1 + W[i, W_R + 2] * s2
    fy = W[i, W_R + 3] * s0 + W[i, W_R + 4] * s1 + W[i, W_R + 5] * s2
    fz = W[i, W_R + 6] * s0 + W[i, W_R + 7] * s1 + W[i, W_R + 8] * s2
    nx = W[i, W_R + 0] * s3 + W[i, W_R + 1] * s4 + W[i, W_R + 2] * s5
    ny = W[i, W_R + 3] * s3 + W[i, W_R + 4] * s4 + W[i, W_R + 5] * s5
    nz = W[i, W_R + 6] * s3 + W[i, W_R + 7] * s4 + W[i, W_R + 8] * s5
    px, py, pz = W[i, W_P + 0], W[i, W_P + 1], W[i, W_P + 2]
    W[dr, dc] += fx
    W[dr, dc + 1] += fy
    W[dr, dc + 2] += fz
    W[dr, dc + 3] += nx + py * fz - pz * fy
    W[dr, dc + 4] += ny + pz * fx - px * fz
    W[dr, dc + 5] += nz + px * fy - py * fx


@jit(inline="always")
def _inertia_to_parent_add(W, i, sr, sc, dr, dc, tr, tc):
    """W[dr, dc:dc+36] += X* Ic X^-1, Ic = W[sr, sc:sc+36]: a symmetric 6x6
    inertia of body i in its parent's frame.

    Ic = [[A, B], [B^T, D]] (linear, angular blocks).  Rotated blocks
    A' = R A R^T, B' = R B R^T, D' = R D R^T, then the shift by P = [p]x:
    top-right Y = B' - A' P, bottom-right D' + P Y - B'^T P.  W[tr, tc:tc+36]
    is scratch (A', B', D', then Y)."""
    # T[0:9] = A', T[9:18] = B', T[18:27] = D'  (R M R^T, M = 3x3 block at
    # (r0, c0)); A' and D' are symmetric: their upper triangles, mirrored
    for blk in range(3):
        r0 = 0 if blk < 2 else 3
        c0 = 0 if blk == 0 else 3
        for a in range(3):
            # m_a = row a of R M: (R M)[a, k] = sum_l R[a, l] M[l, k]
            m0 = (W[i, W_R + 3 * a] * W[sr, sc + 6 * r0 + c0]
                  + W[i, W_R + 3 * a + 1] * W[sr, sc + 6 * (r0 + 1) + c0]
                  + W[i, W_R + 3 * a + 2] * W[sr, sc + 6 * (r0 + 2) + c0])
            m1 = (W[i, W_R + 3 * a] * W[sr, sc + 6 * r0 + c0 + 1]
                  + W[i, W_R + 3 * a + 1] * W[sr, sc + 6 * (r0 + 1) + c0 + 1]
                  + W[i, W_R + 3 * a + 2] * W[sr, sc + 6 * (r0 + 2) + c0 + 1])
            m2 = (W[i, W_R + 3 * a] * W[sr, sc + 6 * r0 + c0 + 2]
                  + W[i, W_R + 3 * a + 1] * W[sr, sc + 6 * (r0 + 1) + c0 + 2]
                  + W[i, W_R + 3 * a + 2] * W[sr, sc + 6 * (r0 + 2) + c0 + 2])
            for b in range(a if blk != 1 else 0, 3):
                v = m0 * W[i, W_R + 3 * b] + m1 * W[i, W_R + 3 * b + 1] + m2 * W[i, W_R + 3 * b + 2]
                W[tr, tc + 9 * blk + 3 * a + b] = v
                if blk != 1:
                    W[tr, tc + 9 * blk + 3 * b + a] = v
    px, py, pz = W[i, W_P], W[i, W_P + 1], W[i, W_P + 2]
    # Y = B' - A' P; (M P)[a, :] = m_a x p with
    # P = [[0, -pz, py], [pz, 0, -px], [-py, px, 0]]
    for a in range(3):
        a0, a1, a2 = W[tr, tc + 3 * a], W[tr, tc + 3 * a + 1], W[tr, tc + 3 * a + 2]
        W[tr, tc + 27 + 3 * a] = W[tr, tc + 9 + 3 * a] - (a1 * pz - a2 * py)
        W[tr, tc + 27 + 3 * a + 1] = W[tr, tc + 9 + 3 * a + 1] - (a2 * px - a0 * pz)
        W[tr, tc + 27 + 3 * a + 2] = W[tr, tc + 9 + 3 * a + 2] - (a0 * py - a1 * px)
    for a in range(3):
        for b in range(3):
            W[dr, dc + 6 * a + b] += W[tr, tc + 3 * a + b]
            W[dr, dc + 6 * a + 3 + b] += W[tr, tc + 27 + 3 * a + b]
            W[dr, dc + 6 * (3 + b) + a] += W[tr, tc + 27 + 3 * a + b]
    # bottom-right: D' + P Y - B'^T P (symmetric: the upper triangle, mirrored)
    Y = tc + 27
    B = tc + 9
    for a in range(3):
        for b in range(a, 3):
            # (P Y)[a, b] = sum_k P[a, k] Y[k, b]
            if a == 0:
                py_ab = -pz * W[tr, Y + 3 + b] + py * W[tr, Y + 6 + b]
            elif a == 1:
                py_ab = pz * W[tr, Y + b] - px * W[tr, Y + 6 + b]
            else:
                py_ab = -py * W[tr, Y + b] + px * W[tr, Y + 3 + b]
            # (B'^T P)[a, b] = sum_k B'[k, a] P[k, b]
            if b == 0:
                bp_ab = W[tr, B + 3 + a] * pz - W[tr, B + 6 + a] * py
            elif b == 1:
                bp_ab = -W[tr, B + a] * pz + W[tr, B + 6 + a] * px
            else:
                bp_ab = W[tr, B + a] * py - W[tr, B + 3 + a] * px
            v = W[tr, tc + 18 + 3 * a + b] + py_ab - bp_ab
            W[dr, dc + 6 * (3 + a) + 3 + b] += v
            if b != a:
                W[dr, dc + 6 * (3 + b) + 3 + a] += v


@jit(inline="always")
def _cross_motion_axis(W, vr, vc, jt, ax, ay, az, rate, dr, dc):
    """W[dr, dc:dc+6] = v x (S qdot), v = W[vr, vc:vc+6], for a one-DOF joint
    of axis (ax, ay, az)."""
    v0, v1, v2 = W[vr, vc], W[vr, vc + 1], W[vr, vc + 2]
    v3, v4, v5 = W[vr, vc + 3], W[vr, vc + 4], W[vr, vc + 5]
    mx, my, mz = ax * rate, ay * rate, az * rate
    if jt == J_REVOLUTE:  # S qd = (0, w a): (v_ang x 0 + v_lin x m, v_ang x m)
        W[dr, dc] = v1 * mz - v2 * my
        W[dr, dc + 1] = v2 * mx - v0 * mz
        W[dr, dc + 2] = v0 * my - v1 * mx
        W[dr, dc + 3] = v4 * mz - v5 * my
        W[dr, dc + 4] = v5 * mx - v3 * mz
        W[dr, dc + 5] = v3 * my - v4 * mx
    else:  # S qd = (a qd, 0): (v_ang x m, 0)
        W[dr, dc] = v4 * mz - v5 * my
        W[dr, dc + 1] = v5 * mx - v3 * mz
        W[dr, dc + 2] = v3 * my - v4 * mx
        W[dr, dc + 3] = 0.0
        W[dr, dc + 4] = 0.0
        W[dr, dc + 5] = 0.0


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
    v0, v1, v2 = W[vr, vc], W[vr, vc + 1], W[vr, vc + 2]
    v3, v4, v5 = W[vr, vc + 3], W[vr, vc + 4], W[vr, vc + 5]
    f0, f1, f2 = W[fr, fc], W[fr, fc + 1], W[fr, fc + 2]
    f3, f4, f5 = W[fr, fc + 3], W[fr, fc + 4], W[fr, fc + 5]
    W[dr, dc] += v4 * f2 - v5 * f1
    W[dr, dc + 1] += v5 * f0 - v3 * f2
    W[dr, dc + 2] += v3 * f1 - v4 * f0
    W[dr, dc + 3] += v4 * f5 - v5 * f4 + v1 * f2 - v2 * f1
    W[dr, dc + 4] += v5 * f3 - v3 * f5 + v2 * f0 - v0 * f2
    W[dr, dc + 5] += v3 * f4 - v4 * f3 + v0 * f1 - v1 * f0


@jit(inline="always")
def _add_axis(jt, ax, ay, az, x, W, r, c):
    """W[r, c:c+6] += S x for a one-DOF joint."""
    if jt == J_REVOLUTE:
        W[r, c + 3] += ax * x
        W[r, c + 4] += ay * x
        W[r, c + 5] += az * x
    else:
        W[r, c] += ax * x
        W[r, c + 1] += ay * x
        W[r, c + 2] += az * x


@jit(inline="always")
def _axis_dot(jt, ax, ay, az, W, r, c):
    """S^T f, f = W[r, c:c+6], for a one-DOF joint."""
    if jt == J_REVOLUTE:
        return ax * W[r, c + 3] + ay * W[r, c + 4] + az * W[r, c + 5]
    return ax * W[r, c] + ay * W[r, c + 1] + az * W[r, c + 2]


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
            _add_axis(jt, body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2], v[vi],
                      W, i, W_V)


# ------------------------------------------------------------------------ RNEA

@jit(nrt=False, forceinline=False)
def rnea(topo, body, gravity, q, v, a, W, tau):
    """tau = M(q) a + C(q, v) v + g(q)  (Featherstone's RNEA, Table 5.1)."""
    forward_kinematics(topo, body, q, W)
    nb = topo.shape[0]
    A0 = S_VEC        # the world's acceleration -g (scratch row)
    TMP = S_VEC + 6
    for k in range(3):
        W[nb, A0 + k] = -gravity[k]
        W[nb, A0 + 3 + k] = 0.0
    for i in range(nb):
        jt = topo[i, T_JTYPE]
        vi = topo[i, T_VI]
        p = topo[i, T_PARENT]
        ax, ay, az = body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2]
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
            _cross_motion_axis(W, i, W_V, jt, ax, ay, az, v[vi], nb, TMP)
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
            tau[vi] = _axis_dot(jt, body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2],
                                W, i, W_F)
        p = topo[i, T_PARENT]
        if p >= 0:
            _force_to_parent_add(W, i, i, W_F, p, W_F)


# ------------------------------------------------------------------------ CRBA

@jit(nrt=False, forceinline=False)
def crba(topo, body, q, W, H):
    """Joint-space mass matrix H(q) (composite rigid bodies, Table 6.2)."""
    forward_kinematics(topo, body, q, W)
    nb = topo.shape[0]
    F = S_M1   # up to six force columns of the scratch row, 6 floats per column
    T = S_M2
    for i in range(nb):
        for k in range(36):
            W[i, W_IA + k] = body[i, B_I6 + k]
    for i in range(nb - 1, -1, -1):
        p = topo[i, T_PARENT]
        if p >= 0:
            _inertia_to_parent_add(W, i, i, W_IA, p, W_IA, nb, T)
    H[:, :] = 0.0
    for i in range(nb):
        jt = topo[i, T_JTYPE]
        vi = topo[i, T_VI]
        ncol = 6 if jt == J_FREE else 1
        ax, ay, az = body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2]
        for c in range(ncol):
            col = F + 6 * c
            if jt == J_FREE:
                for a in range(6):
                    W[nb, col + a] = W[i, W_IA + 6 * a + c]
            elif jt == J_REVOLUTE:
                for a in range(6):
                    W[nb, col + a] = (W[i, W_IA + 6 * a + 3] * ax + W[i, W_IA + 6 * a + 4] * ay
                                      + W[i, W_IA + 6 * a + 5] * az)
            else:
                for a in range(6):
                    W[nb, col + a] = (W[i, W_IA + 6 * a + 0] * ax + W[i, W_IA + 6 * a + 1] * ay
                                      + W[i, W_IA + 6 * a + 2] * az)
        # diagonal block
        for c in range(ncol):
            col = F + 6 * c
            if jt == J_FREE:
                for r in range(6):
                    H[vi + r, vi + c] = W[nb, col + r]
            else:
                H[vi, vi] = _axis_dot(jt, ax, ay, az, W, nb, col)
        j = i
        while topo[j, T_PARENT] >= 0:
            pj = topo[j, T_PARENT]
            for c in range(ncol):
                col = F + 6 * c
                for k in range(6):
                    W[nb, T + k] = 0.0
                _force_to_parent_add(W, j, nb, col, nb, T)
                for k in range(6):
                    W[nb, col + k] = W[nb, T + k]
            j = pj
            jtj = topo[j, T_JTYPE]
            vj = topo[j, T_VI]
            bx, by, bz = body[j, B_AXIS], body[j, B_AXIS + 1], body[j, B_AXIS + 2]
            for c in range(ncol):
                col = F + 6 * c
                if jtj == J_FREE:
                    for r in range(6):
                        H[vj + r, vi + c] = W[nb, col + r]
                        H[vi + c, vj + r] = W[nb, col + r]
                else:
                    h = _axis_dot(jtj, bx, by, bz, W, nb, col)
                    H[vj, vi + c] = h
                    H[vi + c, vj] = h


# ------------------------------------------------------------------------- ABA

@jit(inline="always")
def _chol6_solve(W, ar, ac, br, bc, lr, lc, dr, dc):
    """Solve the SPD 6x6 system A x = b (Cholesky), A = W[ar, ac:ac+36],
    b = W[br, bc:bc+6], x into W[dr, dc:dc+6], the factor into W[lr, lc:lc+36]."""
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
    _aba_at(topo, body, gravity, q, 0, v, 0, tau, W, qdd, 0)


@jit(nrt=False, forceinline=False)
def _aba_at(topo, body, gravity, q, qo, v, vo, tau, W, qdd, do):
    """:func:`aba` on q = q[qo:], v = v[vo:], into qdd[do:] (offsets: no slices)."""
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
        ax, ay, az = body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2]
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
            _cross_motion_axis(W, i, W_V, jt, ax, ay, az, v[vo + vi], i, W_A)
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
    PA = S_VEC + 6
    for i in range(nb - 1, -1, -1):
        jt = topo[i, T_JTYPE]
        p = topo[i, T_PARENT]
        if jt == J_FREE:
            continue  # the root: solved in pass 3
        vi = topo[i, T_VI]
        ax, ay, az = body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2]
        for r in range(6):
            if jt == J_REVOLUTE:
                W[i, W_U + r] = (W[i, W_IA + 6 * r + 3] * ax + W[i, W_IA + 6 * r + 4] * ay
                                 + W[i, W_IA + 6 * r + 5] * az)
            else:
                W[i, W_U + r] = (W[i, W_IA + 6 * r + 0] * ax + W[i, W_IA + 6 * r + 1] * ay
                                 + W[i, W_IA + 6 * r + 2] * az)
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
                W[nb, A0 + k] = -gravity[k]
                W[nb, A0 + 3 + k] = 0.0
            _motion_to_child(W, i, nb, A0, nb, PA)
        else:
            _motion_to_child(W, i, p, W_A, nb, PA)
        if jt == J_FREE:
            # I^A (a' + qdd) = tau - p^A, a' = X a_world  =>  a = I^A^-1 (tau - p^A)
            for k in range(6):
                W[nb, M1 + k] = tau[vi + k] - W[i, W_F + k]
            _chol6_solve(W, i, W_IA, nb, M1, nb, T, i, W_A)
            for k in range(6):
                qdd[do + vi + k] = W[i, W_A + k] - W[nb, PA + k]
        else:
            ax, ay, az = body[i, B_AXIS], body[i, B_AXIS + 1], body[i, B_AXIS + 2]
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
                fl += W[i, W_OR + 3 * a + k] * W[nb, S_VEC + k]
                fa += W[i, W_OR + 3 * a + k] * W[nb, S_VEC + 3 + k]
            W[nb, S_VEC + 6 + a] = fl
            out[a] += fl
            out[3 + a] += fa
        ox, oy, oz = W[i, W_OP], W[i, W_OP + 1], W[i, W_OP + 2]
        fx, fy, fz = W[nb, S_VEC + 6], W[nb, S_VEC + 7], W[nb, S_VEC + 8]
        out[3] += oy * fz - oz * fy
        out[4] += oz * fx - ox * fz
        out[5] += ox * fy - oy * fx


@jit
def point_jacobian(topo, body, q, W, bi, point, J):
    """Jacobian (6, nv) of a point fixed in body ``bi`` (body coordinates):
    rows are the point's linear velocity and the body's angular velocity, in
    world axes.  Needs nothing but ``q``."""
    forward_kinematics(topo, body, q, W)
    J[:, :] = 0.0
    if bi < 0:
        return
    P = np.empty(3)
    for a in range(3):
        s = W[bi, W_OP + a]
        for k in range(3):
            s += W[bi, W_OR + 3 * a + k] * point[k]
        P[a] = s
    j = bi
    while j >= 0:
        jt = topo[j, T_JTYPE]
        vj = topo[j, T_VI]
        ncol = 6 if jt == J_FREE else 1
        for c in range(ncol):
            # the joint's motion column in body j's frame
            ml = np.zeros(3)
            ma = np.zeros(3)
            if jt == J_FREE:
                if c < 3:
                    ml[c] = 1.0
                else:
                    ma[c - 3] = 1.0
            elif jt == J_REVOLUTE:
                for k in range(3):
                    ma[k] = body[j, B_AXIS + k]
            else:
                for k in range(3):
                    ml[k] = body[j, B_AXIS + k]
            wl = np.zeros(3)
            wa = np.zeros(3)
            for a in range(3):
                for k in range(3):
                    wl[a] += W[j, W_OR + 3 * a + k] * ml[k]
                    wa[a] += W[j, W_OR + 3 * a + k] * ma[k]
            r0 = P[0] - W[j, W_OP]
            r1 = P[1] - W[j, W_OP + 1]
            r2 = P[2] - W[j, W_OP + 2]
            J[0, vj + c] = wl[0] + wa[1] * r2 - wa[2] * r1
            J[1, vj + c] = wl[1] + wa[2] * r0 - wa[0] * r2
            J[2, vj + c] = wl[2] + wa[0] * r1 - wa[1] * r0
            J[3, vj + c] = wa[0]
            J[4, vj + c] = wa[1]
            J[5, vj + c] = wa[2]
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
            sc[oo + a] = (body_W[0, W_OR + 3 * a] * v0 + body_W[0, W_OR + 3 * a + 1] * v1
                          + body_W[0, W_OR + 3 * a + 2] * v2)
        sc[oo + 3], sc[oo + 4], sc[oo + 5] = _dexp_inv(sc[yo + 3], sc[yo + 4], sc[yo + 5],
                                                       sc[vo + 3], sc[vo + 4], sc[vo + 5])
        for k in range(6, nv):
            sc[oo + k] = sc[vo + k]
    else:
        for k in range(nv):
            sc[oo + k] = sc[vo + k]


@jit(nrt=False, forceinline=False)
def rk4_step(topo, body, gravity, q, v, tau0, tau_half, tau1, dt, W, scratch):
    """One classical RK4 step of (q, v), in place, under the generalized
    forces ``tau0``, ``tau_half``, ``tau1`` at the stage times t, t + dt/2 and
    t + dt (a held torque plus a time-varying disturbance).

    A free base is integrated on its manifold (Munthe-Kaas): RK4 runs on the
    chart q = q0 * exp(theta) around the step's start, with the rate of theta
    from the inverse right Jacobian of SO(3), so the quaternion stays unit by
    construction and the method keeps order 4; the base position is a plain
    vector (p' = R v).
    """
    nq = q.shape[0]
    nv = v.shape[0]
    free = topo[0, T_JTYPE] == J_FREE
    sc = scratch
    Y0 = 0             # the chart point at the step's start
    YK = nv            # the stage's chart point and velocity
    VK = 2 * nv
    KY = 3 * nv        # 4 stages of dy/dt
    KV = 7 * nv        # 4 stages of dv/dt
    QK = 11 * nv       # the stage's configuration
    if free:
        for k in range(3):
            sc[Y0 + k] = q[k]
            sc[Y0 + 3 + k] = 0.0
        for k in range(6, nv):
            sc[Y0 + k] = q[k + 1]
    else:
        for k in range(nq):
            sc[Y0 + k] = q[k]
    for s in range(4):
        h = 0.0 if s == 0 else (0.5 * dt if s < 3 else dt)
        for k in range(nv):
            if s > 0:
                sc[YK + k] = sc[Y0 + k] + h * sc[KY + (s - 1) * nv + k]
                sc[VK + k] = v[k] + h * sc[KV + (s - 1) * nv + k]
            else:
                sc[YK + k] = sc[Y0 + k]
                sc[VK + k] = v[k]
        _chart_to_q(free, q, sc, YK, nq, nv, QK)
        if s == 0:
            _aba_at(topo, body, gravity, sc, QK, sc, VK, tau0, W, sc, KV)
        elif s < 3:
            _aba_at(topo, body, gravity, sc, QK, sc, VK, tau_half, W, sc, KV + s * nv)
        else:
            _aba_at(topo, body, gravity, sc, QK, sc, VK, tau1, W, sc, KV + s * nv)
        _chart_rates(free, W, sc, YK, VK, nv, KY + s * nv)
    for k in range(nv):
        sc[YK + k] = sc[Y0 + k] + dt / 6.0 * (sc[KY + k] + 2.0 * sc[KY + nv + k]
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
def _base_following_bias(rnea_fn, topo, body, zero_g, q, w, nb, X, W, vfull, zacc, b):
    """b = the full velocity product (no gravity) of the motion with joint
    rates w and the base at zero momentum (base velocity -X w, X = Hbb^-1 Hbm)."""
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


@jit(nrt=False, forceinline=False)
def model_torque(topo, body, gravity, nb, q, qd, a, vr, W, scratch, out):
    """out = M(q) a + C(q, qd) vr + G(q) (see :func:`model_torque_with`), by
    this module's algorithms."""
    model_torque_with(rnea, crba, topo, body, gravity, nb, q, qd, a, vr, W, scratch, out)


@jit(inline="always")
def model_torque_with(rnea_fn, crba_fn, topo, body, gravity, nb, q, qd, a, vr, W, scratch, out):
    """out = M(q) a + C(q, qd) vr + G(q): the torque a model-based law asks of
    its joint-space model (CTC: vr = qd; SMC: a, vr the sliding reference).

    ``nb`` = 0: the tree's own joint space (fixed base), with gravity.
    ``nb`` = 3 or 6: Umetani and Yoshida's generalized inertia H*(q) and its
    Christoffel matrix C*, at zero momentum, no gravity.

    C is the Christoffel matrix, so C(q, qd) vr is the symmetric bilinear
    form Gamma(vr, qd) of the velocity product c(w) = C(q, w) w, recovered
    by polarisation: Gamma(u, w) = c((u + w) / 2) - c((u - w) / 2).  O(n)
    for a fixed base (two RNEA passes); a floating base adds a CRBA.
    ``q`` is the full configuration (its base part does not matter: H* and
    C* are invariant to the base pose).  ``rnea_fn`` and ``crba_fn`` are the
    algorithms (this module's, or :mod:`spacearm.models.planar`'s).
    """
    nv = q.shape[0] if nb == 0 else (q.shape[0] - 1 if nb == 6 else q.shape[0])
    n = nv - nb
    vfull = scratch[nv * nv:nv * nv + nv]
    zacc = scratch[nv * nv + nv:nv * nv + 2 * nv]
    b = scratch[nv * nv + 2 * nv:nv * nv + 3 * nv]
    L = scratch[nv * nv + 4 * nv:nv * nv + 4 * nv + 36]
    zero_g = L[0:3]
    if nb == 0:   # (the views of the floating case are made below only: a
        #           reshape costs as much as a small RNEA pass)
        for k in range(nv):
            vfull[k] = 0.5 * (vr[k] + qd[k])
        rnea_fn(topo, body, gravity, q, vfull, a, W, out)
        same = True
        for k in range(nv):
            if vr[k] != qd[k]:
                same = False
        if not same:
            for k in range(3):
                zero_g[k] = 0.0
            for k in range(nv):
                vfull[k] = 0.5 * (vr[k] - qd[k])
                zacc[k] = 0.0
            rnea_fn(topo, body, zero_g, q, vfull, zacc, W, b)
            for k in range(nv):
                out[k] -= b[k]
        return
    H = scratch[0:nv * nv].reshape((nv, nv))
    u = scratch[nv * nv + 3 * nv:nv * nv + 4 * nv]
    X = scratch[nv * nv + 4 * nv + 36:nv * nv + 4 * nv + 36 + 6 * nv][:nb * n].reshape((nb, n))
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
    w = u   # reuse
    for sign in (1.0, -1.0):
        for j in range(n):
            w[j] = 0.5 * (vr[j] + sign * qd[j])
        _base_following_bias(rnea_fn, topo, body, zero_g, q, w, nb, X, W, vfull, zacc, b)
        for j in range(n):
            s = b[nb + j]
            for k in range(nb):
                s -= X[k, j] * b[k]
            out[j] += sign * s
