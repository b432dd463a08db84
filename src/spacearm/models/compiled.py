"""Compiled (numba) dynamics shared by the simulator and the controllers.

Plants, chosen by an integer code so that one compiled kernel serves all:

* ``PLANT_FIXED``: the paper's two-link arm in closed form (sympy), state
  ``(q1, q2, qd1, qd2)``, paper eq. (2)-(3);
* ``PLANT_FREE``: the two-link arm on a planar free-floating base in closed
  form, state ``(x0, y0, th0, q1, q2, xd0, yd0, thd0, qd1, qd2)``;
* ``PLANT_TREE``: any :class:`~spacearm.models.robot.Robot` (URDF), state
  ``(q (nq), v (nv))``, by the O(n) algorithms of :mod:`spacearm.models.spatial`;
* ``PLANT_PLANAR``: a Robot whose bodies all move in the x-y plane
  (:func:`spacearm.models.planar.is_planar_layout`), the same data and state,
  by the 3-vector algorithms of :mod:`spacearm.models.planar`.

and the joint-space models a controller can hold of the plant, each through
:func:`model_torque` (``M a + C vr + G``):

* ``MODEL_FIXED``: the fixed-base ``M(q), C(q, qd), G(q)`` in closed form;
* ``MODEL_GIM``: the generalized inertia matrix ``H*(q)`` of the two-link
  free-floating arm with zero momentum (Umetani & Yoshida 1989), its
  Christoffel matrix, and no gravity.  With zero momentum the base coordinates
  are cyclic and the Routhian is ``1/2 qd^T H*(q) qd``, so
  ``H* qdd + C* qd = tau`` exactly;
* ``MODEL_TREE``: a Robot's own joint space (fixed base, with gravity), or
  its H*, C* (planar or free base), by :func:`spatial.model_torque`;
* ``MODEL_PLANAR``: the same for a planar Robot, by :func:`planar.model_torque`.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numba.core.errors import TypingError
from numba.extending import overload

from spacearm._jit import jit, literal_code, shared, version
from spacearm.layout import Layout
from spacearm.models import _generated as gen
from spacearm.models import planar as pl
from spacearm.models import spatial as sp

PLANT_FIXED = 0
PLANT_FREE = 1
PLANT_TREE = 2
PLANT_PLANAR = 3
MODEL_FIXED = 0
MODEL_GIM = 1
MODEL_TREE = 2
MODEL_PLANAR = 3

# the parameter vector of a tree plant or model: gravity, base DOF, then the
# body table of spatial (nb x BODY_SIZE)
TREE = Layout("tree", head=(("gravity", 3), ("n_base", 1)))
TREE_HEAD, TREE_GRAVITY, TREE_NBASE = TREE.constants()

STATE_SIZE = {PLANT_FIXED: 4, PLANT_FREE: 10}
# indices of (q1, q2) and (qd1, qd2) in each plant's state
JOINT_POS = {PLANT_FIXED: (0, 1), PLANT_FREE: (3, 4)}
JOINT_VEL = {PLANT_FIXED: (2, 3), PLANT_FREE: (8, 9)}


@jit(nrt=False)
def joint_offset(plant):
    """Index of q1 in the state; velocities start at half the state."""
    return 0 if plant == PLANT_FIXED else 3


@jit(nrt=False)
def solve_spd(A, b, n, L, out):
    """Solve A x = b for a symmetric positive definite n x n A (Cholesky).

    ``L`` is an n x n workspace; ``out`` receives x.  Allocation free.
    """
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if d <= 0.0:
            for i in range(n):
                out[i] = np.nan
            return
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    for i in range(n):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * out[k]
        out[i] = v / L[i, i]
    for i in range(n - 1, -1, -1):
        v = out[i]
        for k in range(i + 1, n):
            v -= L[k, i] * out[k]
        out[i] = v / L[i, i]


DYN_WORK = 5 * 25 + 2 * 5 + 8 + 6   # used by the dynamics (see _views)
CTRL_WORK = DYN_WORK                     # start of the controllers' scratch
WORK_SIZE = DYN_WORK + 64


@jit
def make_work():
    """One flat scratch array for the dynamics, allocated once per run.

    A single array (not a tuple of them) keeps calls cheap in the hot loop;
    :func:`_views` carves it into the matrices each function needs.
    """
    return np.zeros(WORK_SIZE)


@jit(inline="always")
def _views(work):
    """(M5, C5, L5, D1, D2, v5, r5, dH, X) as views into ``work``."""
    M5 = work[0:25].reshape((5, 5))
    C5 = work[25:50].reshape((5, 5))
    L5 = work[50:75].reshape((5, 5))
    D1 = work[75:100].reshape((5, 5))
    D2 = work[100:125].reshape((5, 5))
    v5 = work[125:130]
    r5 = work[130:135]
    dH = work[135:143].reshape((2, 2, 2))
    X = work[143:149].reshape((3, 2))
    return M5, C5, L5, D1, D2, v5, r5, dH, X


@jit
def plant_accel(plant, p, x, tau1, tau2, work, acc):
    """Accelerations of ``plant`` at state ``x`` under joint torques.

    ``acc`` receives ``qdd`` (2) or ``xdd`` (5).  Paper eq. (2):
    ``M qdd = tau - C qd - G`` (the disturbance is folded into ``tau``).
    """
    if plant == PLANT_FIXED:
        acc[0], acc[1] = gen.fb_accel(p, x[0], x[1], x[2], x[3], tau1, tau2)
    else:
        M5, C5, L5, D1, D2, v5, r5, _, _ = _views(work)
        gen.ff_terms(p, x[0], x[1], x[2], x[3], x[4],
                     x[5], x[6], x[7], x[8], x[9], M5, C5)
        for i in range(5):
            v = 0.0
            for j in range(5):
                v -= C5[i, j] * x[5 + j]
            r5[i] = v
        r5[3] += tau1
        r5[4] += tau2
        solve_spd(M5, r5, 5, L5, acc)


@jit(nrt=False)
def gim_terms(p, q1, q2, qd1, qd2, work, M, C):
    """Generalized inertia matrix H*(q) and its Christoffel matrix C*(q, qd).

    H* = Hmm - Hbm^T Hbb^-1 Hbm with b the base (x0, y0, th0) and m the
    joints, from the free-floating mass matrix at th0 = 0 (H* does not depend
    on the base pose).  dH*/dq_k comes from dM/dq_k by the chain rule,
    d(Hbb^-1) = -Hbb^-1 dHbb Hbb^-1.  X = Hbb^-1 Hbm by two Cholesky solves;
    nothing is allocated.
    """
    M5, C5, L5, D1, D2, v5, r5, dH, X = _views(work)
    gen.ff_mass(p, 0.0, 0.0, 0.0, q1, q2, M5)
    gen.ff_mass_dq1(p, 0.0, 0.0, 0.0, q1, q2, D1)
    gen.ff_mass_dq2(p, 0.0, 0.0, 0.0, q1, q2, D2)
    for c in range(2):   # X = Hbb^-1 Hbm (3x2), column by column
        for i in range(3):
            r5[i] = M5[i, 3 + c]
        solve_spd(M5, r5, 3, L5, v5)
        for i in range(3):
            X[i, c] = v5[i]
    for i in range(2):   # H* = Hmm - Hbm^T X
        for j in range(2):
            h = M5[3 + i, 3 + j]
            for m in range(3):
                h -= M5[m, 3 + i] * X[m, j]
            M[i, j] = h
    for k in range(2):   # d(Hbm^T Hbb^-1 Hbm) = dHbm^T X + X^T dHbm - X^T dHbb X
        D = D1 if k == 0 else D2
        for i in range(2):
            for j in range(2):
                d = D[3 + i, 3 + j]
                for m in range(3):
                    d -= D[m, 3 + i] * X[m, j] + X[m, i] * D[m, 3 + j]
                    for n in range(3):
                        d += X[m, i] * D[m, n] * X[n, j]
                dH[k, i, j] = d
    for i in range(2):
        for j in range(2):
            c = 0.0
            for k in range(2):
                qdk = qd1 if k == 0 else qd2
                c += 0.5 * (dH[k, i, j] + dH[j, i, k] - dH[i, j, k]) * qdk
            C[i, j] = c


CLOSED_MODEL_WORK = WORK_SIZE + 10   # work, M (4), C (4), G (2)


@jit(inline="always")
def tree_views(topo, p, n, work):
    """A tree's packed parameters and scratch as the algorithms take them:
    (body table, gravity, base DOF, nv, nq, workspace W, floats of work used)."""
    nbod = topo.shape[0]
    nb = int(p[TREE_NBASE])
    nv = n + nb
    nq = nv + 1 if nb == 6 else nv
    body = p[TREE_HEAD:TREE_HEAD + nbod * sp.BODY_SIZE].reshape((nbod, sp.BODY_SIZE))
    ws = (nbod + 1) * sp.W_SIZE
    W = work[0:ws].reshape((nbod + 1, sp.W_SIZE))
    return body, p[TREE_GRAVITY:TREE_GRAVITY + 3], nb, nv, nq, W, ws


def tree_model_work_size(n_bodies: int, nq: int, nv: int) -> int:
    return (n_bodies + 1) * sp.W_SIZE + sp.model_scratch_size(nv) + nq


def model_torque(model, mt, mp, mw, q, qd, a, vr, out):
    """out = M(q) a + C(q, qd) vr + G(q) of a controller's joint-space model
    (compiled code only; ``model`` is a compile-time constant).

    ``mt`` (topology) and ``mw`` (scratch) serve ``MODEL_TREE``; the closed
    forms use ``mw`` for their matrices.  ``q``, ``qd``: the joints only.
    """
    raise NotImplementedError("model_torque runs in compiled code only")


@jit(inline="always")
def _tree_model_torque(torque_fn, mt, mp, mw, q, qd, a, vr, out):
    """``torque_fn`` (spatial's or planar's ``model_torque``) on the packed tree."""
    n = q.shape[0]
    body, gravity, nb, nv, nq, W, ws = tree_views(mt, mp, n, mw)
    ms = sp.model_scratch_size(nv)
    scratch = mw[ws:ws + ms]
    qfull = mw[ws + ms:ws + ms + nq]
    for k in range(nq - n):
        qfull[k] = 0.0
    if nb == 6:
        qfull[6] = 1.0   # identity base attitude: H*, C* do not depend on it
    for k in range(n):
        qfull[nq - n + k] = q[k]
    torque_fn(mt, body, gravity, nb, qfull, qd, a, vr, W, scratch, out)


@jit(inline="always")
def _closed_views(mw):
    return (mw[WORK_SIZE:WORK_SIZE + 4].reshape((2, 2)),
            mw[WORK_SIZE + 4:WORK_SIZE + 8].reshape((2, 2)), mw[WORK_SIZE + 8:WORK_SIZE + 10])


@jit(inline="always")
def _closed_combine(M, C, G, a, vr, out):
    for i in range(2):
        out[i] = M[i, 0] * a[0] + M[i, 1] * a[1] + C[i, 0] * vr[0] + C[i, 1] * vr[1] + G[i]


@overload(model_torque, inline="always")
def _model_torque(model, mt, mp, mw, q, qd, a, vr, out):
    call = _model_call(literal_code(model, "model"), version())

    def impl(model, mt, mp, mw, q, qd, a, vr, out):
        call(mt, mp, mw, q, qd, a, vr, out)
    return impl


@cache
def _model_call(MODEL: int, VERSION: int):
    """The model of ``MODEL`` as a function of its own, compiled once and
    inlined by every controller that uses it (:func:`spacearm._jit.shared`)."""
    def call(mt, mp, mw, q, qd, a, vr, out):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return
        _model_terms(MODEL, mt, mp, mw, q, qd, a, vr, out)
    return shared(call, "model", MODEL)


def _model_terms(model, mt, mp, mw, q, qd, a, vr, out):
    raise NotImplementedError("_model_terms runs in compiled code only")


@overload(_model_terms, inline="always")
def _model_terms_impl(model, mt, mp, mw, q, qd, a, vr, out):
    code = literal_code(model, "model")
    if code == MODEL_TREE:
        def impl(model, mt, mp, mw, q, qd, a, vr, out):
            _tree_model_torque(sp.model_torque, mt, mp, mw, q, qd, a, vr, out)
    elif code == MODEL_PLANAR:
        def impl(model, mt, mp, mw, q, qd, a, vr, out):
            _tree_model_torque(pl.model_torque, mt, mp, mw, q, qd, a, vr, out)
    elif code == MODEL_FIXED:
        def impl(model, mt, mp, mw, q, qd, a, vr, out):
            M, C, G = _closed_views(mw)
            gen.fb_terms(mp, q[0], q[1], qd[0], qd[1], M, C, G)
            _closed_combine(M, C, G, a, vr, out)
    elif code == MODEL_GIM:   # H*, C* of the two-link free flyer; no gravity
        def impl(model, mt, mp, mw, q, qd, a, vr, out):
            M, C, G = _closed_views(mw)
            gim_terms(mp, q[0], q[1], qd[0], qd[1], mw[0:WORK_SIZE], M, C)
            G[0] = 0.0
            G[1] = 0.0
            _closed_combine(M, C, G, a, vr, out)
    else:
        raise TypingError(f"model: no joint-space model has code {code}")
    return impl


@jit
def _fixed_mass_matrices(p, q):
    out = np.zeros((q.shape[0], 2, 2))
    for k in range(q.shape[0]):
        gen.fb_mass(p, q[k, 0], q[k, 1], out[k])
    return out


@jit
def _gim_mass_matrices(p, q):
    out = np.zeros((q.shape[0], 2, 2))
    work = make_work()
    C = np.zeros((2, 2))
    for k in range(q.shape[0]):
        gim_terms(p, q[k, 0], q[k, 1], 0.0, 0.0, work, out[k], C)
    return out


def mass_matrices(plant: int, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Joint-space mass matrices along a path: q is (N, 2), result (N, 2, 2).

    For ``PLANT_FREE`` this is the generalized inertia matrix H*(q).  One
    compiled loop per plant: the fixed base's does not carry (nor compile,
    15 s of CPU) the free flyer's linear algebra.
    """
    return (_fixed_mass_matrices if plant == PLANT_FIXED else _gim_mass_matrices)(p, q)
