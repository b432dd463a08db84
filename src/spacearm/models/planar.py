"""Compiled rigid-body algorithms for planar trees, on 3-vectors (numba).

A tree is *planar* when every body moves in the world's x-y plane: each
joint placement is a rotation about z (and any translation), revolute axes
are along z and prismatic axes lie in the plane (:func:`is_planar_layout`).
The paper's arm, SPART-style planar test beds and ``base="planar"`` robots
are.  Their motion then lives in three coordinates, and Featherstone's
algorithms run on planar spatial vectors (Featherstone 2008, section 2.17)
at a fraction of the cost of the 6-vector ones of :mod:`spacearm.models.spatial`:
3x3 instead of 6x6 inertias, and no 3-D rotations.

The functions take the same tree arrays and workspace as their
:mod:`~spacearm.models.spatial` counterparts (same signatures), so a caller
swaps one for the other; the workspace columns are reused with these
meanings:

* ``W_R``: (cos, sin) of the body's angle in its parent, ``W_P``: (x, y) of
  its origin in the parent;
* ``W_V``, ``W_A``, ``W_F``: planar motion and force vectors, (x, y, z-angular),
  in the body's own frame (Pinocchio's order, linear first);
* ``W_IA``: a 3x3 inertia, row major; ``W_U``, ``W_UU`` as in ABA, and
  ``W_D`` holds 1 / D (one division per joint).

Exactness: a planar motion (vx, vy, wz) meets only the (x, y, z-angular)
sub-block of a body's 6x6 spatial inertia, and the force cross product of two
such vectors has no out-of-plane part that a planar joint could feel, so the
joint-space dynamics are those of the 6-vector algorithms, not an
approximation (the tests compare both to 1e-12).  The out-of-plane
inertia products and the z component of gravity load only the joint
bearings.
"""

from __future__ import annotations

import math

import numpy as np

from spacearm._jit import jit
from spacearm.layout import (
    ANG,
    COS,
    I_THTH,
    I_THX,
    I_THY,
    I_XTH,
    I_XX,
    I_XY,
    I_YTH,
    I_YX,
    I_YY,
    LIN,
    MAT3,
    SIN,
    TH,
    VEC3,
    VEC6,
    XX,
    YX,
    X,
    Y,
    Z,
)
from spacearm.models.spatial import (
    B_AXIS,
    B_I6,
    B_POS,
    B_ROT,
    J_PRISMATIC,
    J_REVOLUTE,
    S_M1,
    T_JTYPE,
    T_PARENT,
    T_QI,
    T_VI,
    W_A,
    W_D,
    W_F,
    W_IA,
    W_P,
    W_R,
    W_U,
    W_UU,
    W_V,
    model_torque_on,
)

_TOL = 1e-12

# the planar block (rows and columns linear x, linear y, angular z) of a 6x6
# spatial inertia, row major
_PX, _PY, _PTH = LIN + X, LIN + Y, ANG + Z
I6_XX = VEC6 * _PX + _PX
I6_XY = VEC6 * _PX + _PY
I6_XTH = VEC6 * _PX + _PTH
I6_YY = VEC6 * _PY + _PY
I6_YTH = VEC6 * _PY + _PTH
I6_THTH = VEC6 * _PTH + _PTH


def is_planar_layout(topo: np.ndarray, body: np.ndarray) -> bool:
    """True when the tree's own frames keep z along the world's z: every
    placement a rotation about z, revolute axes along z, prismatic axes in
    the x-y plane (and no free root)."""
    for i in range(topo.shape[0]):
        jt = int(topo[i, T_JTYPE])
        R = body[i, B_ROT:B_ROT + MAT3].reshape(3, 3)
        axis = body[i, B_AXIS:B_AXIS + VEC3]
        if abs(R[2, 2] - 1.0) > _TOL or np.any(np.abs(R[2, :2]) > _TOL) \
                or np.any(np.abs(R[:2, 2]) > _TOL):
            return False
        if jt == J_REVOLUTE:
            if abs(axis[0]) > _TOL or abs(axis[1]) > _TOL:
                return False
        elif jt == J_PRISMATIC:
            if abs(axis[2]) > _TOL:
                return False
        else:   # a free root
            return False
    return True


# The functions below index the workspace element by element and keep
# vectors in scalars: a slice of an array is a new array object in compiled
# code (with a reference count to keep), which at this size costs more than
# the arithmetic.

# ----------------------------------------------------------------- kinematics

@jit(inline="always")
def _placement(topo, body, q, qo, W, i):
    """(cos, sin, x, y) of body i in its parent at q (read from ``q[qo:]``),
    also stored in W_R, W_P."""
    c0 = body[i, B_ROT + XX]   # a rotation about z: (cos, sin) its first column
    s0 = body[i, B_ROT + YX]
    px = body[i, B_POS + X]
    py = body[i, B_POS + Y]
    qi = q[qo + topo[i, T_QI]]
    if topo[i, T_JTYPE] == J_REVOLUTE:
        th = body[i, B_AXIS + Z] * qi
        cq = math.cos(th)
        sq = math.sin(th)
        c = c0 * cq - s0 * sq
        s = s0 * cq + c0 * sq
    else:
        ax = body[i, B_AXIS + X]
        ay = body[i, B_AXIS + Y]
        px += (c0 * ax - s0 * ay) * qi
        py += (s0 * ax + c0 * ay) * qi
        c = c0
        s = s0
    W[i, W_R + COS] = c
    W[i, W_R + SIN] = s
    W[i, W_P + X] = px
    W[i, W_P + Y] = py
    return c, s, px, py


@jit(inline="always")
def _to_child(c, s, px, py, x, y, w):
    """Planar motion (x, y, w) of the parent frame in the child's frame
    (child at (px, py), turned by (c, s) = (cos, sin))."""
    lx = x - w * py
    ly = y + w * px
    return c * lx + s * ly, -s * lx + c * ly, w


@jit(inline="always")
def _parent_motion(topo, W, i, col, pose, world):
    """The motion vector at column ``col`` of body i's parent, in body i's
    frame (``pose`` = (cos, sin, x, y) of body i in its parent); the world's
    is (gx, gy, 0), ``world`` = (gx, gy)."""
    c, s, px, py = pose
    gx, gy = world
    p = topo[i, T_PARENT]
    if p < 0:
        return _to_child(c, s, px, py, gx, gy, 0.0)
    return _to_child(c, s, px, py, W[p, col + X], W[p, col + Y], W[p, col + TH])


@jit(inline="always")
def _force_to_parent_add(W, i, p, fx, fy, n, col):
    """W[p, col:col+3] += planar force (fx, fy, n) of body i, in the parent's frame."""
    c = W[i, W_R + COS]
    s = W[i, W_R + SIN]
    gx = c * fx - s * fy
    gy = s * fx + c * fy
    W[p, col + X] += gx
    W[p, col + Y] += gy
    W[p, col + TH] += n + W[i, W_P + X] * gy - W[i, W_P + Y] * gx


@jit(inline="always")
def _inertia_to_parent_add(W, i, p, inertia):
    """W[p, W_IA:] += X^T I X: the symmetric 3x3 inertia I of body i, given
    by its upper triangle ``inertia`` = (i00, i01, i02, i11, i12, i22), in its
    parent's frame, X = [[c, s, e], [-s, c, f], [0, 0, 1]] the parent-to-child
    motion transform (e = s px - c py, f = c px + s py)."""
    i00, i01, i02, i11, i12, i22 = inertia
    c = W[i, W_R + COS]
    s = W[i, W_R + SIN]
    px = W[i, W_P + X]
    py = W[i, W_P + Y]
    e = s * px - c * py
    f = c * px + s * py
    # Y = I X, by rows of I (of its last row, only the last entry is needed)
    y00 = i00 * c - i01 * s
    y01 = i00 * s + i01 * c
    y02 = i00 * e + i01 * f + i02
    y10 = i01 * c - i11 * s
    y11 = i01 * s + i11 * c
    y12 = i01 * e + i11 * f + i12
    y22 = i02 * e + i12 * f + i22
    # X^T Y: rows (c, -s, 0), (s, c, 0), (e, f, 1) of X^T
    o00 = c * y00 - s * y10
    o01 = c * y01 - s * y11
    o02 = c * y02 - s * y12
    o11 = s * y01 + c * y11
    o12 = s * y02 + c * y12
    o22 = e * y02 + f * y12 + y22
    W[p, W_IA + I_XX] += o00
    W[p, W_IA + I_XY] += o01
    W[p, W_IA + I_XTH] += o02
    W[p, W_IA + I_YX] += o01
    W[p, W_IA + I_YY] += o11
    W[p, W_IA + I_YTH] += o12
    W[p, W_IA + I_THX] += o02
    W[p, W_IA + I_THY] += o12
    W[p, W_IA + I_THTH] += o22


@jit(inline="always")
def _body_inertia(body, i):
    """(i00, i01, i02, i11, i12, i22): the planar block (linear x, y and
    angular z) of body i's spatial inertia about its origin."""
    return (body[i, B_I6 + I6_XX], body[i, B_I6 + I6_XY], body[i, B_I6 + I6_XTH],
            body[i, B_I6 + I6_YY], body[i, B_I6 + I6_YTH], body[i, B_I6 + I6_THTH])


@jit(inline="always")
def _store_inertia(W, i, inertia):
    """W[i, W_IA:] = the symmetric 3x3 inertia of upper triangle ``inertia``."""
    i00, i01, i02, i11, i12, i22 = inertia
    W[i, W_IA + I_XX] = i00
    W[i, W_IA + I_XY] = i01
    W[i, W_IA + I_XTH] = i02
    W[i, W_IA + I_YX] = i01
    W[i, W_IA + I_YY] = i11
    W[i, W_IA + I_YTH] = i12
    W[i, W_IA + I_THX] = i02
    W[i, W_IA + I_THY] = i12
    W[i, W_IA + I_THTH] = i22


@jit(inline="always")
def _axis(topo, body, i):
    """The joint's motion subspace S = (sx, sy, sw)."""
    if topo[i, T_JTYPE] == J_REVOLUTE:
        return 0.0, 0.0, body[i, B_AXIS + Z]
    return body[i, B_AXIS + X], body[i, B_AXIS + Y], 0.0


@jit(inline="always")
def _body_velocity(topo, W, i, pose, axis, rate):
    """Body i's velocity v = X v_parent + S rate, stored in W_V, and the
    velocity product c = v x (S rate) (its angular part is zero):
    (vx, vy, w, cx, cy).  ``pose`` = (cos, sin, x, y) of body i in its
    parent, ``axis`` = S = (sx, sy, sw)."""
    sx, sy, sw = axis
    vx, vy, w = _parent_motion(topo, W, i, W_V, pose, (0.0, 0.0))
    mx, my, mw = sx * rate, sy * rate, sw * rate
    # crm(v) m = (-w m_y + v_y m_w, w m_x - v_x m_w, 0)
    cx = -w * my + vy * mw
    cy = w * mx - vx * mw
    vx += mx
    vy += my
    w += mw
    W[i, W_V + X] = vx
    W[i, W_V + Y] = vy
    W[i, W_V + TH] = w
    return vx, vy, w, cx, cy


@jit(inline="always")
def _bias_force(inertia, v):
    """v x* (I v) for a planar v = (vx, vy, w) and the inertia of upper
    triangle ``inertia`` (Featherstone's crf)."""
    i00, i01, i02, i11, i12, i22 = inertia
    vx, vy, w = v
    hx = i00 * vx + i01 * vy + i02 * w
    hy = i01 * vx + i11 * vy + i12 * w
    return -w * hy, w * hx, vx * hy - vy * hx


# ------------------------------------------------------------------------ RNEA

# the algorithms are calls of their own, never forced inline (spacearm._jit.shared)
@jit(nrt=False, forceinline=False)
def rnea(topo, body, gravity, q, v, a, W, tau):
    """tau = M(q) a + C(q, v) v + g(q) of a planar tree (RNEA on 3-vectors)."""
    nb = topo.shape[0]
    for i in range(nb):
        pose = _placement(topo, body, q, 0, W, i)
        vi = topo[i, T_VI]
        sx, sy, sw = _axis(topo, body, i)
        vx, vy, w, cx, cy = _body_velocity(topo, W, i, pose, (sx, sy, sw), v[vi])
        ax, ay, aw = _parent_motion(topo, W, i, W_A, pose, (-gravity[X], -gravity[Y]))
        # a = X a_p + S qdd + v x (S qd)
        ax += sx * a[vi] + cx
        ay += sy * a[vi] + cy
        aw += sw * a[vi]
        W[i, W_A + X] = ax
        W[i, W_A + Y] = ay
        W[i, W_A + TH] = aw
        inertia = _body_inertia(body, i)
        i00, i01, i02, i11, i12, i22 = inertia
        bx, by, bw = _bias_force(inertia, (vx, vy, w))
        W[i, W_F + X] = i00 * ax + i01 * ay + i02 * aw + bx
        W[i, W_F + Y] = i01 * ax + i11 * ay + i12 * aw + by
        W[i, W_F + TH] = i02 * ax + i12 * ay + i22 * aw + bw
    for i in range(nb - 1, -1, -1):
        fx, fy, n = W[i, W_F + X], W[i, W_F + Y], W[i, W_F + TH]
        sx, sy, sw = _axis(topo, body, i)
        tau[topo[i, T_VI]] = sx * fx + sy * fy + sw * n
        p = topo[i, T_PARENT]
        if p >= 0:
            _force_to_parent_add(W, i, p, fx, fy, n, W_F)


# ------------------------------------------------------------------------ CRBA

@jit(nrt=False, forceinline=False)
def crba(topo, body, q, W, H):
    """Joint-space mass matrix H(q) of a planar tree (composite rigid bodies)."""
    nb = topo.shape[0]
    for i in range(nb):
        _placement(topo, body, q, 0, W, i)
        _store_inertia(W, i, _body_inertia(body, i))
    for i in range(nb - 1, -1, -1):
        p = topo[i, T_PARENT]
        if p >= 0:
            _inertia_to_parent_add(W, i, p, (W[i, W_IA + I_XX], W[i, W_IA + I_XY],
                                             W[i, W_IA + I_XTH], W[i, W_IA + I_YY],
                                             W[i, W_IA + I_YTH], W[i, W_IA + I_THTH]))
    S = W[nb]   # scratch row: the force column carried to the root, at F
    F = S_M1
    for i in range(nb):
        vi = topo[i, T_VI]
        sx, sy, sw = _axis(topo, body, i)
        for r in range(3):
            S[F + r] = (W[i, W_IA + 3 * r + X] * sx + W[i, W_IA + 3 * r + Y] * sy
                        + W[i, W_IA + 3 * r + TH] * sw)
        H[vi, vi] = sx * S[F + X] + sy * S[F + Y] + sw * S[F + TH]
        j = i
        while topo[j, T_PARENT] >= 0:
            pj = topo[j, T_PARENT]
            fx, fy, n = S[F + X], S[F + Y], S[F + TH]
            S[F + X] = 0.0
            S[F + Y] = 0.0
            S[F + TH] = 0.0
            _force_to_parent_add(W, j, nb, fx, fy, n, F)
            j = pj
            bx, by, bw = _axis(topo, body, j)
            h = bx * S[F + X] + by * S[F + Y] + bw * S[F + TH]
            vj = topo[j, T_VI]
            H[vj, vi] = h
            H[vi, vj] = h


# ------------------------------------------------------------------------- ABA

@jit(nrt=False, forceinline=False)
def aba(topo, body, gravity, q, v, tau, W, qdd):
    """Forward dynamics of a planar tree: qdd with M qdd + C v + g = tau, O(n)."""
    _aba_at(topo, body, gravity, (q, 0), (v, 0), tau, W, (qdd, 0))


@jit(inline="always")
def _aba_at(topo, body, gravity, q_at, v_at, tau, W, qdd_at):
    """:func:`aba` reading q at ``q[qo:]``, v at ``v[vo:]`` and writing qdd at
    ``qdd[do:]``, given as the addresses ``q_at`` = (q, qo), ``v_at`` = (v, vo),
    ``qdd_at`` = (qdd, do) (inlined into the RK4 stages, which keep their
    stage points in one scratch array)."""
    q, qo = q_at
    v, vo = v_at
    qdd, do = qdd_at
    nb = topo.shape[0]
    # pass 1: velocities, velocity products c (W_A), I^A = I, p^A = v x* I v (W_F)
    for i in range(nb):
        pose = _placement(topo, body, q, qo, W, i)
        vx, vy, w, cx, cy = _body_velocity(topo, W, i, pose, _axis(topo, body, i),
                                           v[vo + topo[i, T_VI]])
        W[i, W_A + X] = cx
        W[i, W_A + Y] = cy
        W[i, W_A + TH] = 0.0
        inertia = _body_inertia(body, i)
        _store_inertia(W, i, inertia)
        bx, by, bw = _bias_force(inertia, (vx, vy, w))
        W[i, W_F + X] = bx
        W[i, W_F + Y] = by
        W[i, W_F + TH] = bw
    # pass 2: articulated inertias, leaves to root
    for i in range(nb - 1, -1, -1):
        vi = topo[i, T_VI]
        p = topo[i, T_PARENT]
        i00, i01, i02 = W[i, W_IA + I_XX], W[i, W_IA + I_XY], W[i, W_IA + I_XTH]
        i11, i12, i22 = W[i, W_IA + I_YY], W[i, W_IA + I_YTH], W[i, W_IA + I_THTH]
        # U = I^A S and D = S^T U, with the zeros of S left out (a product
        # with a zero is not folded away in IEEE arithmetic)
        if topo[i, T_JTYPE] == J_REVOLUTE:   # S = (0, 0, sw)
            sw = body[i, B_AXIS + Z]
            u0 = i02 * sw
            u1 = i12 * sw
            u2 = i22 * sw
            inv_d = 1.0 / (sw * u2)
            u = tau[vi] - sw * W[i, W_F + TH]
        else:                                # S = (sx, sy, 0)
            sx = body[i, B_AXIS + X]
            sy = body[i, B_AXIS + Y]
            u0 = i00 * sx + i01 * sy
            u1 = i01 * sx + i11 * sy
            u2 = i02 * sx + i12 * sy
            inv_d = 1.0 / (sx * u0 + sy * u1)
            u = tau[vi] - (sx * W[i, W_F + X] + sy * W[i, W_F + Y])
        W[i, W_U + X] = u0
        W[i, W_U + Y] = u1
        W[i, W_U + TH] = u2
        W[i, W_D] = inv_d
        W[i, W_UU] = u
        if p >= 0:
            # I^a = I^A - U U^T / D;  p^a = p^A + I^a c + U u / D
            d0, d1, d2 = u0 * inv_d, u1 * inv_d, u2 * inv_d
            a00 = i00 - u0 * d0
            a01 = i01 - u0 * d1
            a02 = i02 - u0 * d2
            a11 = i11 - u1 * d1
            a12 = i12 - u1 * d2
            a22 = i22 - u2 * d2
            cx, cy, cw = W[i, W_A + X], W[i, W_A + Y], W[i, W_A + TH]
            fx = W[i, W_F + X] + a00 * cx + a01 * cy + a02 * cw + d0 * u
            fy = W[i, W_F + Y] + a01 * cx + a11 * cy + a12 * cw + d1 * u
            n = W[i, W_F + TH] + a02 * cx + a12 * cy + a22 * cw + d2 * u
            _inertia_to_parent_add(W, i, p, (a00, a01, a02, a11, a12, a22))
            _force_to_parent_add(W, i, p, fx, fy, n, W_F)
    # pass 3: accelerations, root to leaves
    for i in range(nb):
        pose = (W[i, W_R + COS], W[i, W_R + SIN], W[i, W_P + X], W[i, W_P + Y])
        ax, ay, aw = _parent_motion(topo, W, i, W_A, pose, (-gravity[X], -gravity[Y]))
        ax += W[i, W_A + X]
        ay += W[i, W_A + Y]
        aw += W[i, W_A + TH]
        x = ((W[i, W_UU] - (W[i, W_U + X] * ax + W[i, W_U + Y] * ay + W[i, W_U + TH] * aw))
             * W[i, W_D])
        qdd[do + topo[i, T_VI]] = x
        if topo[i, T_JTYPE] == J_REVOLUTE:
            W[i, W_A + X] = ax
            W[i, W_A + Y] = ay
            W[i, W_A + TH] = aw + body[i, B_AXIS + Z] * x
        else:
            W[i, W_A + X] = ax + body[i, B_AXIS + X] * x
            W[i, W_A + Y] = ay + body[i, B_AXIS + Y] * x
            W[i, W_A + TH] = aw


# ----------------------------------------------------------------- integration

@jit(nrt=False, forceinline=False)
def rk4_step(topo, body, gravity, state, taus, dt, work):
    """One classical RK4 step of ``state`` = (q, v) in place (``spatial.rk4_step``'s
    contract and scratch: ``taus`` = (tau0, tau_half, tau1), ``work`` = (W,
    scratch); a planar tree has nq = nv, so no chart is needed, and 5 nv
    floats of the scratch are used: the stage point (q, v), the weighted sums
    of the stages' rates, and the stage's accelerations)."""
    q, v = state
    tau0, tau_half, tau1 = taus
    W, scratch = work
    n = v.shape[0]
    for k in range(n):
        scratch[k] = q[k]            # stage point q
        scratch[n + k] = v[k]        # stage point v
        scratch[2 * n + k] = 0.0     # sum of w_s q'
        scratch[3 * n + k] = 0.0     # sum of w_s v'
    for s in range(4):
        tau = tau0 if s == 0 else (tau_half if s < 3 else tau1)
        _aba_at(topo, body, gravity, (scratch, 0), (scratch, n), tau, W, (scratch, 4 * n))
        w = 1.0 if (s == 0 or s == 3) else 2.0
        h = 0.5 * dt if s < 2 else dt
        for k in range(n):
            vk = scratch[n + k]
            ak = scratch[4 * n + k]
            scratch[2 * n + k] += w * vk
            scratch[3 * n + k] += w * ak
            if s < 3:
                scratch[k] = q[k] + h * vk
                scratch[n + k] = v[k] + h * ak
    for k in range(n):
        q[k] += dt / 6.0 * scratch[2 * n + k]
        v[k] += dt / 6.0 * scratch[3 * n + k]


# ------------------------------------------- the controller's joint-space model

_model_torque = model_torque_on(rnea, crba)


@jit(nrt=False, forceinline=False)
def model_torque(topo, body, gravity, nb, state, motion, work, out):
    """``spatial.model_torque`` (M a + C vr + G, or H*, C* for a planar base;
    ``state`` = (q, qd), ``motion`` = (a, vr), ``work`` = (W, scratch)) on the
    planar algorithms."""
    _model_torque(topo, body, gravity, nb, state, motion, work, out)
