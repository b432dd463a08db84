"""The paper's two-link arm in closed form: a backend of :class:`Robot`.

The equations of motion of the two-link planar arm are derived once from the
Lagrangian with sympy (:mod:`spacearm.models.derivation`, written to
``_generated.py``) and compiled by numba.  A Robot whose tree is that arm
(:func:`recognize`: two revolute joints about z, links in the x-y plane, on a
fixed base with gravity along -y, or on a planar floating base without
gravity) runs on them: the same dynamics as the tree algorithms to rounding,
several times cheaper.

* fixed base (paper eq. 1-3): state ``(q1, q2, qd1, qd2)``,
  ``M(q) qdd + C(q, qd) qd + G(q) + T_d = tau``; the model a controller holds
  is ``M, C, G`` themselves;
* planar floating base: state ``(x0, y0, th0, q1, q2, xd0, yd0, thd0, qd1,
  qd2)`` (the base's centre of mass and yaw, world-frame rates), the 5x5 mass
  matrix inverted by a Cholesky solve; the model is the generalized inertia
  matrix H*(q) at zero momentum (Umetani and Yoshida 1989) and its
  Christoffel matrix: with zero momentum the base coordinates are cyclic and
  the Routhian is ``1/2 qd^T H*(q) qd``, so ``H* qdd + C* qd = tau`` exactly.

The fixed base's hot pair (the plant's RK4, the controller's M, C, G) takes sin
and cos from :mod:`spacearm._fastmath` (no libm call; within a few ulps of
glibc's, docs/paper-notes.md); :data:`FIXED_GLIBC` (``Robot.using(GLIBC)``) is
the same backend on glibc's sin and cos, the results of before issue 22 bit for
bit.

:class:`FixedArmForms` and :class:`FreeArmForms` are the Python face of the
same compiled functions (``robot.closed_form``): the tests check them against
the paper's Properties 1-3, MuJoCo and the tree algorithms.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from spacearm._fastmath import sincos, sincos_shift
from spacearm._jit import jit, view
from spacearm.disturbances import disturbed2, disturbed2_fast
from spacearm.layout import Layout
from spacearm.models import _generated as gen
from spacearm.models.backends import NO_TOPOLOGY, Backend
from spacearm.models.params import ArmParams, BaseParams, to_vector
from spacearm.validation import SpacearmError

# ---- layouts
# the two joints (columns of M, C; entries of q, tau)
J1, J2 = 0, 1
# the states of the two plants
FIXED_STATE = Layout("two-link state", head=tuple((f, 1) for f in ("q1", "q2", "qd1", "qd2")))
_, X_Q1, X_Q2, X_QD1, X_QD2 = FIXED_STATE.constants()
FREE_STATE = Layout("free-floating two-link state", head=tuple((f, 1) for f in (
    "x0", "y0", "th0", "q1", "q2", "xd0", "yd0", "thd0", "qd1", "qd2")))
(FREE_SIZE, F_X0, F_Y0, F_TH0, F_Q1, F_Q2, F_XD0, F_YD0, F_THD0, F_QD1,
 F_QD2) = FREE_STATE.constants()
N_POS = F_XD0           # generalized coordinates of the free flyer (5)
N_BASE = F_Q1           # of its base (3): x0, y0, th0
# the closed forms' scratch: the free flyer's 5x5 mass matrix, Coriolis
# matrix, Cholesky factor, the two derivatives dM/dq1, dM/dq2, two 5-vectors,
# dH*/dq (2x2x2) and X = Hbb^-1 Hbm (3x2)
SCRATCH = (("M5", 25), ("C5", 25), ("L5", 25), ("D1", 25), ("D2", 25), ("v5", 5), ("r5", 5),
           ("dH", 8), ("X", 6))
# the free flyer's plant work: the scratch, then its RK4 stage vectors
FREE_WORK = Layout("free-floating two-link plant work", head=SCRATCH + (
    ("acc", N_POS), ("k1", FREE_SIZE), ("k2", FREE_SIZE), ("k3", FREE_SIZE),
    ("k4", FREE_SIZE), ("tmp", FREE_SIZE), ("end", 0)))
(_, W_M5, W_C5, W_L5, W_D1, W_D2, W_V5, W_R5, W_DH, W_X, W_ACC, W_K1, W_K2, W_K3, W_K4,
 W_TMP, W_END) = FREE_WORK.constants()
# a controller's model: the scratch, then M, C (2x2) and G (2)
MODEL_WORK = Layout("two-link model work", head=SCRATCH + (("M", 4), ("C", 4), ("G", 2),
                                                           ("end", 0)))
_, *_SCR, MW_M, MW_C, MW_G, MW_END = MODEL_WORK.constants()
SCRATCH_END = W_ACC   # the scratch ends where the free flyer's stages start


class ClosedFixedPlant(NamedTuple):
    topo: np.ndarray     # unused (the closed form has no tree)
    params: np.ndarray   # ArmParams packed (``params.PARAM_NAMES``)
    work: np.ndarray     # unused


class ClosedFixedPlantGlibc(NamedTuple):
    """:class:`ClosedFixedPlant` on glibc's sin and cos (:data:`FIXED_GLIBC`)."""
    topo: np.ndarray
    params: np.ndarray
    work: np.ndarray


class ClosedFreePlant(NamedTuple):
    topo: np.ndarray
    params: np.ndarray   # ArmParams and BaseParams packed
    work: np.ndarray     # FREE_WORK


class ClosedFixedModel(NamedTuple):
    topo: np.ndarray
    params: np.ndarray
    work: np.ndarray     # MODEL_WORK


class ClosedFixedModelGlibc(NamedTuple):
    topo: np.ndarray
    params: np.ndarray
    work: np.ndarray     # MODEL_WORK


class GimModel(NamedTuple):
    topo: np.ndarray
    params: np.ndarray
    work: np.ndarray     # MODEL_WORK


# ------------------------------------------------------------------- compiled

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


@jit(inline="always")
def _scratch(work):
    """(M5, C5, L5, D1, D2, v5, r5, dH, X) as views into a work vector."""
    return (view(work[W_M5:W_C5], (5, 5)), view(work[W_C5:W_L5], (5, 5)),
            view(work[W_L5:W_D1], (5, 5)), view(work[W_D1:W_D2], (5, 5)),
            view(work[W_D2:W_V5], (5, 5)), work[W_V5:W_R5], work[W_R5:W_DH],
            view(work[W_DH:W_X], (2, 2, 2)), view(work[W_X:W_ACC], (3, 2)))


@jit
def free_accel(p, x, tau1, tau2, work, acc):
    """Accelerations ``acc`` (5) of the free flyer at state ``x`` under joint
    torques (paper eq. 2: ``M xdd = tau - C xd``, the disturbance folded into
    tau)."""
    M5, C5, L5, D1, D2, v5, r5, _, _ = _scratch(work)
    gen.ff_terms(p, x[F_X0], x[F_Y0], x[F_TH0], x[F_Q1], x[F_Q2],
                 x[F_XD0], x[F_YD0], x[F_THD0], x[F_QD1], x[F_QD2], M5, C5)
    for i in range(N_POS):
        v = 0.0
        for j in range(N_POS):
            v -= C5[i, j] * x[N_POS + j]
        r5[i] = v
    r5[F_Q1] += tau1
    r5[F_Q2] += tau2
    solve_spd(M5, r5, N_POS, L5, acc)


@jit(nrt=False)
def gim_terms(p, q1, q2, qd1, qd2, work, M, C):
    """Generalized inertia matrix H*(q) and its Christoffel matrix C*(q, qd).

    H* = Hmm - Hbm^T Hbb^-1 Hbm with b the base (x0, y0, th0) and m the
    joints, from the free-floating mass matrix at th0 = 0 (H* does not depend
    on the base pose).  dH*/dq_k comes from dM/dq_k by the chain rule,
    d(Hbb^-1) = -Hbb^-1 dHbb Hbb^-1.  X = Hbb^-1 Hbm by two Cholesky solves;
    nothing is allocated.
    """
    M5, C5, L5, D1, D2, v5, r5, dH, X = _scratch(work)
    gen.ff_mass(p, 0.0, 0.0, 0.0, q1, q2, M5)
    gen.ff_mass_dq1(p, 0.0, 0.0, 0.0, q1, q2, D1)
    gen.ff_mass_dq2(p, 0.0, 0.0, 0.0, q1, q2, D2)
    for c in range(2):   # X = Hbb^-1 Hbm (3x2), column by column
        for i in range(N_BASE):
            r5[i] = M5[i, N_BASE + c]
        solve_spd(M5, r5, N_BASE, L5, v5)
        for i in range(N_BASE):
            X[i, c] = v5[i]
    for i in range(2):   # H* = Hmm - Hbm^T X
        for j in range(2):
            h = M5[N_BASE + i, N_BASE + j]
            for m in range(N_BASE):
                h -= M5[m, N_BASE + i] * X[m, j]
            M[i, j] = h
    for k in range(2):   # d(Hbm^T Hbb^-1 Hbm) = dHbm^T X + X^T dHbm - X^T dHbb X
        D = D1 if k == J1 else D2
        for i in range(2):
            for j in range(2):
                d = D[N_BASE + i, N_BASE + j]
                for m in range(N_BASE):
                    d -= D[m, N_BASE + i] * X[m, j] + X[m, i] * D[m, N_BASE + j]
                    for n in range(N_BASE):
                        d += X[m, i] * D[m, n] * X[n, j]
                dH[k, i, j] = d
    for i in range(2):
        for j in range(2):
            c = 0.0
            for k in range(2):
                qdk = qd1 if k == J1 else qd2
                c += 0.5 * (dH[k, i, j] + dH[j, i, k] - dH[i, j, k]) * qdk
            C[i, j] = c


@jit(inline="always")
def fixed_step(plant, x, t, dt, tau, dist):
    """RK4 of the fixed-base arm in scalars, the default (the hot path of the
    paper's runs): the stages' sin and cos of q1, q2 from the step's start by
    ``sincos_shift`` (the angle of a stage is q + d, |d| = |h q'| small), the
    disturbance's sines by ``_fastmath.sin``, no libm call, one division per
    stage; within 1e-13 of :data:`FIXED_GLIBC`'s results (docs/paper-notes.md)."""
    p = plant.params
    q1, q2, w1, w2 = x[X_Q1], x[X_Q2], x[X_QD1], x[X_QD2]
    h = 0.5 * dt
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    u1, u2 = disturbed2_fast(tau, dist, t)
    a1, a2 = gen.fb_accel_sc(p, s1, c1, s2, c2, w1, w2, u1, u2)
    u1, u2 = disturbed2_fast(tau, dist, t + h)
    sb1, cb1 = sincos_shift(q1, s1, c1, h * w1)
    sb2, cb2 = sincos_shift(q2, s2, c2, h * w2)
    b1, b2 = gen.fb_accel_sc(p, sb1, cb1, sb2, cb2, w1 + h * a1, w2 + h * a2, u1, u2)
    sc1, cc1 = sincos_shift(q1, s1, c1, h * (w1 + h * a1))
    sc2, cc2 = sincos_shift(q2, s2, c2, h * (w2 + h * a2))
    e1, e2 = gen.fb_accel_sc(p, sc1, cc1, sc2, cc2, w1 + h * b1, w2 + h * b2, u1, u2)
    u1, u2 = disturbed2_fast(tau, dist, t + dt)
    sd1, cd1 = sincos_shift(q1, s1, c1, dt * (w1 + h * b1))
    sd2, cd2 = sincos_shift(q2, s2, c2, dt * (w2 + h * b2))
    d1, d2 = gen.fb_accel_sc(p, sd1, cd1, sd2, cd2, w1 + dt * e1, w2 + dt * e2, u1, u2)
    x[X_Q1] = q1 + dt / 6.0 * (w1 + 2.0 * (w1 + h * a1) + 2.0 * (w1 + h * b1) + (w1 + dt * e1))
    x[X_Q2] = q2 + dt / 6.0 * (w2 + 2.0 * (w2 + h * a2) + 2.0 * (w2 + h * b2) + (w2 + dt * e2))
    x[X_QD1] = w1 + dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * e1 + d1)
    x[X_QD2] = w2 + dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * e2 + d2)


@jit(inline="always")
def fixed_step_glibc(plant, x, t, dt, tau, dist):
    """RK4 of the fixed-base arm on glibc's sin and cos (:data:`FIXED_GLIBC`: the
    results of before issue 22 bit for bit): the disturbance at the step's three
    distinct times, once each."""
    p = plant.params
    q1, q2, w1, w2 = x[X_Q1], x[X_Q2], x[X_QD1], x[X_QD2]
    h = 0.5 * dt
    u1, u2 = disturbed2(tau, dist, t)
    a1, a2 = gen.fb_accel(p, q1, q2, w1, w2, u1, u2)
    u1, u2 = disturbed2(tau, dist, t + h)
    b1, b2 = gen.fb_accel(p, q1 + h * w1, q2 + h * w2, w1 + h * a1, w2 + h * a2, u1, u2)
    c1, c2 = gen.fb_accel(p, q1 + h * (w1 + h * a1), q2 + h * (w2 + h * a2),
                          w1 + h * b1, w2 + h * b2, u1, u2)
    u1, u2 = disturbed2(tau, dist, t + dt)
    d1, d2 = gen.fb_accel(p, q1 + dt * (w1 + h * b1), q2 + dt * (w2 + h * b2),
                          w1 + dt * c1, w2 + dt * c2, u1, u2)
    x[X_Q1] = q1 + dt / 6.0 * (w1 + 2.0 * (w1 + h * a1) + 2.0 * (w1 + h * b1) + (w1 + dt * c1))
    x[X_Q2] = q2 + dt / 6.0 * (w2 + 2.0 * (w2 + h * a2) + 2.0 * (w2 + h * b2) + (w2 + dt * c2))
    x[X_QD1] = w1 + dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    x[X_QD2] = w2 + dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)


@jit
def _free_deriv(p, x, t, tau, dist, work, acc, out):
    t1, t2 = disturbed2(tau, dist, t)
    free_accel(p, x, t1, t2, work, acc)
    for i in range(N_POS):
        out[i] = x[N_POS + i]
        out[N_POS + i] = acc[i]


@jit(inline="always")
def free_step(plant, x, t, dt, tau, dist):
    """RK4 of the free-floating arm in place on ``x``."""
    p, w = plant.params, plant.work
    acc = w[W_ACC:W_K1]
    k1 = w[W_K1:W_K2]
    k2 = w[W_K2:W_K3]
    k3 = w[W_K3:W_K4]
    k4 = w[W_K4:W_TMP]
    tmp = w[W_TMP:W_END]
    n = x.shape[0]
    _free_deriv(p, x, t, tau, dist, w, acc, k1)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    _free_deriv(p, tmp, t + 0.5 * dt, tau, dist, w, acc, k2)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    _free_deriv(p, tmp, t + 0.5 * dt, tau, dist, w, acc, k3)
    for i in range(n):
        tmp[i] = x[i] + dt * k3[i]
    _free_deriv(p, tmp, t + dt, tau, dist, w, acc, k4)
    for i in range(n):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@jit(inline="always")
def _model_views(mw):
    return (view(mw[MW_M:MW_C], (2, 2)), view(mw[MW_C:MW_G], (2, 2)), mw[MW_G:MW_END])


@jit(inline="always")
def _combine(M, C, G, a, vr, out):
    for i in range(2):
        out[i] = (M[i, J1] * a[J1] + M[i, J2] * a[J2] + C[i, J1] * vr[J1] + C[i, J2] * vr[J2]
                  + G[i])


@jit(inline="always")
def fixed_torque(model, q, qd, a, vr, out):
    """M a + C vr + G of the fixed-base arm (eq. 23's model terms)."""
    M, C, G = _model_views(model.work)
    gen.fb_terms_fast(model.params, q[J1], q[J2], qd[J1], qd[J2], M, C, G)
    _combine(M, C, G, a, vr, out)


@jit(inline="always")
def fixed_torque_glibc(model, q, qd, a, vr, out):
    """:func:`fixed_torque` on glibc's sin and cos."""
    M, C, G = _model_views(model.work)
    gen.fb_terms(model.params, q[J1], q[J2], qd[J1], qd[J2], M, C, G)
    _combine(M, C, G, a, vr, out)


@jit(inline="always")
def gim_torque(model, q, qd, a, vr, out):
    """H* a + C* vr of the free-floating arm at zero momentum (no gravity)."""
    M, C, G = _model_views(model.work)
    gim_terms(model.params, q[J1], q[J2], qd[J1], qd[J2], model.work[W_M5:SCRATCH_END], M, C)
    G[J1] = 0.0
    G[J2] = 0.0
    _combine(M, C, G, a, vr, out)


@jit
def _fixed_mass_matrices(p, q):
    out = np.zeros((q.shape[0], 2, 2))
    for k in range(q.shape[0]):
        gen.fb_mass(p, q[k, J1], q[k, J2], out[k])
    return out


@jit
def _gim_mass_matrices(p, q):
    out = np.zeros((q.shape[0], 2, 2))
    work = np.zeros(SCRATCH_END)
    C = np.zeros((2, 2))
    for k in range(q.shape[0]):
        gim_terms(p, q[k, J1], q[k, J2], 0.0, 0.0, work, out[k], C)
    return out


# ------------------------------------------------------------- the description

@dataclass(frozen=True)
class TwoLink:
    """The paper's arm as parameters: its links, and the base for a floating one."""

    arm: ArmParams
    base: BaseParams | None = None

    @cached_property
    def vector(self) -> np.ndarray:
        """Packed for the generated functions (``params.PARAM_NAMES``)."""
        return to_vector(self.arm, self.base)


def recognize(robot) -> TwoLink | None:
    """The two-link parameters of a Robot whose tree is the paper's arm, else None.

    The arm is two revolute joints about the world's z (joint 1 anywhere in
    the plane, joint 2 along link 1's x axis), links whose centres of mass
    lie in the x-y plane of their frames; a fixed base has gravity along -y
    only (where its joint 1 sits does not enter the dynamics), a floating one
    none, and its base's centre of mass at the base frame's origin.  Only the
    z moment of each inertia enters the planar dynamics.  ``l2`` (the end
    effector's distance, no part of the dynamics) is the x offset of a link
    fixed to link 2 on its x axis, 1 m without one.
    """
    tree = robot.tree
    if robot.base not in ("fixed", "planar") or len(tree.joint_types) != 2:
        return None
    if any(t not in ("revolute", "continuous") for t in tree.joint_types):
        return None
    from spacearm.models import spatial as sp

    body, topo = tree.body, tree.topo
    b1, b2 = (int(b) for b in tree.joint_body)
    nb_base = 0 if robot.base == "fixed" else 3
    if topo.shape[0] != nb_base + 2 or b1 != nb_base or b2 != nb_base + 1:
        return None
    if topo[b2, sp.T_PARENT] != b1 or topo[b1, sp.T_PARENT] != nb_base - 1:
        return None
    eye = np.eye(3).ravel()
    for b in (b1, b2):
        if not (np.array_equal(body[b, sp.B_AXIS:sp.B_AXIS + 3], (0.0, 0.0, 1.0))
                and np.array_equal(body[b, sp.B_ROT:sp.B_ROT + 9], eye)
                and body[b, sp.B_POS + 2] == 0.0 and body[b, sp.B_COM + 2] == 0.0):
            return None
    if body[b2, sp.B_POS + 1] != 0.0:
        return None
    g = robot.gravity
    if robot.base == "fixed":   # (where joint 1 sits does not enter the dynamics)
        if g[0] != 0.0 or g[2] != 0.0:
            return None
    elif np.any(g != 0.0):
        return None

    def link(b):
        return (body[b, sp.B_MASS], body[b, sp.B_COM:sp.B_COM + 3], body[b, sp.B_ICOM + 8])

    (m1, c1, i1), (m2, c2, i2) = link(b1), link(b2)
    if m1 <= 0 or m2 <= 0:
        return None
    l2 = 0.0
    for k, bi in enumerate(tree.link_body):
        pose = tree.link_pose[k]
        if bi == b2 and not np.array_equal(pose, np.eye(4)) and \
                np.array_equal(pose[:3, :3], np.eye(3)) and pose[1, 3] == 0.0 \
                and pose[2, 3] == 0.0 and pose[0, 3] > 0.0:
            l2 = float(pose[0, 3])
    try:
        arm = ArmParams(m=(m1, m2), l=(float(body[b2, sp.B_POS]), l2 if l2 > 0 else 1.0),
                        lc=(c1[0], c2[0]), I=(i1, i2), g=float(-g[1]) + 0.0,
                        lc_perp=(c1[1], c2[1]))
    except (SpacearmError, ValueError):
        return None
    if robot.base == "fixed":
        return TwoLink(arm)
    mb, cb, ib = link(2)
    if mb <= 0 or ib <= 0 or cb[0] != 0.0 or cb[1] != 0.0:
        return None
    return TwoLink(arm, BaseParams(m=float(mb), I=float(ib),
                                   mount=(float(body[b1, sp.B_POS]),
                                          float(body[b1, sp.B_POS + 1]))))


def _scratch_size(robot) -> int:
    return SCRATCH_END


FIXED = Backend(
    name="two-link closed form, fixed base", plant=ClosedFixedPlant, model=ClosedFixedModel,
    step=fixed_step, torque=fixed_torque,
    accepts=lambda robot: robot.base == "fixed" and not robot.coupled
    and robot.two_link is not None,
    plant_params=lambda robot: robot.two_link.vector, plant_work=lambda robot: 0,
    model_params=lambda robot: robot.two_link.vector,
    model_work=lambda robot: MW_END, topology=lambda robot: NO_TOPOLOGY)

# the same on glibc's sin and cos: the results of before issue 22 bit for bit (the
# default FIXED is within 1e-13 of them: docs/paper-notes.md); registered after
# FIXED, which accepts the same robots, so that only Robot.using(GLIBC) chooses it
GLIBC = "two-link closed form, fixed base, glibc"
FIXED_GLIBC = Backend(
    name=GLIBC, plant=ClosedFixedPlantGlibc, model=ClosedFixedModelGlibc,
    step=fixed_step_glibc, torque=fixed_torque_glibc, accepts=FIXED.accepts,
    plant_params=FIXED.plant_params, plant_work=FIXED.plant_work,
    model_params=FIXED.model_params, model_work=FIXED.model_work, topology=FIXED.topology)

FREE = Backend(
    name="two-link closed form, planar floating base", plant=ClosedFreePlant, model=GimModel,
    step=free_step, torque=gim_torque,
    accepts=lambda robot: robot.base == "planar" and not robot.coupled
    and robot.two_link is not None,
    plant_params=lambda robot: robot.two_link.vector, plant_work=lambda robot: W_END,
    model_params=lambda robot: robot.two_link.vector,
    model_work=lambda robot: MW_END, topology=lambda robot: NO_TOPOLOGY)


# ------------------------------------------------------------- the Python face

def as_vector(name: str, value, n: int) -> np.ndarray:
    """A finite float vector of length n, or a SpacearmError naming it."""
    a = np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise SpacearmError(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise SpacearmError(f"{name}: expected finite values, got {a!r}")
    return a


class FixedArmForms:
    """The closed forms of the fixed-base arm (paper eq. 1-3), from Python:
    the same compiled functions the backend runs."""

    def __init__(self, two_link: TwoLink, robot=None) -> None:
        self.params = two_link.arm
        self.vector = two_link.vector
        self.robot = robot   # the Robot these are the closed forms of

    def mass_matrix(self, q) -> np.ndarray:
        q = as_vector("q", q, 2)
        out = np.zeros((2, 2))
        gen.fb_mass(self.vector, q[J1], q[J2], out)
        return out

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """M(q) for an (N, 2) array of configurations, (N, 2, 2)."""
        return _fixed_mass_matrices(self.vector, np.ascontiguousarray(q, dtype=float))

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, qd) in the Christoffel form: M' - 2C is skew-symmetric."""
        q = as_vector("q", q, 2)
        qd = as_vector("qd", qd, 2)
        out = np.zeros((2, 2))
        gen.fb_coriolis(self.vector, q[J1], q[J2], qd[J1], qd[J2], out)
        return out

    def gravity(self, q) -> np.ndarray:
        q = as_vector("q", q, 2)
        out = np.zeros(2)
        gen.fb_gravity(self.vector, q[J1], q[J2], out)
        return out

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd = M^-1 (tau - C qd - G)  (eq. 18)."""
        tau = as_vector("tau", tau, 2)
        h = self.coriolis_matrix(q, qd) @ np.asarray(qd, float) + self.gravity(q)
        return np.linalg.solve(self.mass_matrix(q), tau - h)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau = M qdd + C qd + G  (eq. 2 with T_d = 0)."""
        qdd = as_vector("qdd", qdd, 2)
        return (self.mass_matrix(q) @ qdd + self.coriolis_matrix(q, qd) @ np.asarray(qd, float)
                + self.gravity(q))

    def energy(self, q, qd) -> float:
        """Kinetic plus potential energy [J] (potential zero at y = 0)."""
        q = as_vector("q", q, 2)
        qd = as_vector("qd", qd, 2)
        out = np.zeros(2)
        gen.fb_energy(self.vector, q[J1], q[J2], qd[J1], qd[J2], out)
        return float(out[0] + out[1])

    def end_effector(self, q) -> np.ndarray:
        q = as_vector("q", q, 2)
        out = np.zeros(2)
        gen.fb_end_effector(self.vector, q[J1], q[J2], out)
        return out

    def jacobian(self, q) -> np.ndarray:
        """d(end effector)/dq, (2, 2)."""
        q = as_vector("q", q, 2)
        out = np.zeros((2, 2))
        gen.fb_jacobian(self.vector, q[J1], q[J2], out)
        return out


class FreeArmForms:
    """The closed forms of the free-floating arm, from Python: positions
    ``x = (x0, y0, th0, q1, q2)``, rates ``xd``."""

    def __init__(self, two_link: TwoLink, robot=None) -> None:
        self.arm = two_link.arm
        self.base = two_link.base
        self.vector = two_link.vector
        self.robot = robot   # the Robot these are the closed forms of

    def _pos(self, x):
        return as_vector("x", x, N_POS)

    def initial_state(self, q0, qd0=(0.0, 0.0), base_pose=(0.0, 0.0, 0.0),
                      base_velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
        """The full state (base pose, joints, base velocity, joint rates)."""
        return np.concatenate([as_vector("base_pose", base_pose, N_BASE),
                               as_vector("q0", q0, 2),
                               as_vector("base_velocity", base_velocity, N_BASE),
                               as_vector("qd0", qd0, 2)])

    def zero_momentum_state(self, q0, qd0=(0.0, 0.0), base_pose=(0.0, 0.0, 0.0)) -> np.ndarray:
        """The state whose base velocity makes the linear and angular momentum zero."""
        x = self.initial_state(q0, qd0, base_pose)
        M = self.mass_matrix(x[:N_POS])
        x[F_XD0:F_QD1] = -np.linalg.solve(M[:N_BASE, :N_BASE], M[:N_BASE, N_BASE:] @ x[F_QD1:])
        return x

    def mass_matrix(self, x) -> np.ndarray:
        out = np.zeros((N_POS, N_POS))
        gen.ff_mass(self.vector, *self._pos(x), out)
        return out

    def coriolis_matrix(self, x, xd) -> np.ndarray:
        out = np.zeros((N_POS, N_POS))
        gen.ff_coriolis(self.vector, *self._pos(x), *as_vector("xd", xd, N_POS), out)
        return out

    def forward_dynamics(self, x, xd, tau) -> np.ndarray:
        """xdd (5,) under joint torques ``tau`` (2,); the base is unactuated."""
        tau = as_vector("tau", tau, 2)
        Q = np.concatenate([np.zeros(N_BASE), tau]) - self.coriolis_matrix(x, xd) @ np.asarray(xd)
        return np.linalg.solve(self.mass_matrix(x), Q)

    def energy(self, x, xd) -> float:
        xd = as_vector("xd", xd, N_POS)
        return float(0.5 * xd @ self.mass_matrix(x) @ xd)

    def center_of_mass(self, x) -> np.ndarray:
        out = np.zeros(2)
        gen.ff_com(self.vector, *self._pos(x), out)
        return out

    def momentum(self, x, xd) -> tuple[np.ndarray, float]:
        """Linear momentum (2,) [kg m/s] and angular momentum about the
        system's centre of mass [kg m^2/s]."""
        x = self._pos(x)
        p = self.mass_matrix(x) @ as_vector("xd", xd, N_POS)
        linear = p[F_X0:F_TH0]
        r = self.center_of_mass(x) - x[F_X0:F_TH0]   # p[th0]: about the base's centre
        return linear, float(p[F_TH0] - (r[0] * linear[1] - r[1] * linear[0]))

    def generalized_inertia(self, q) -> np.ndarray:
        """H*(q) = Hmm - Hbm^T Hbb^-1 Hbm: joint-space inertia at zero momentum."""
        q = as_vector("q", q, 2)
        M = np.zeros((2, 2))
        C = np.zeros((2, 2))
        gim_terms(self.vector, q[J1], q[J2], 0.0, 0.0, np.zeros(SCRATCH_END), M, C)
        return M

    def generalized_coriolis(self, q, qd) -> np.ndarray:
        """C*(q, qd): Christoffel matrix of H*, so H* qdd + C* qd = tau at zero momentum."""
        q = as_vector("q", q, 2)
        qd = as_vector("qd", qd, 2)
        M = np.zeros((2, 2))
        C = np.zeros((2, 2))
        gim_terms(self.vector, q[J1], q[J2], qd[J1], qd[J2], np.zeros(SCRATCH_END), M, C)
        return C

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """H*(q) along an (N, 2) path."""
        return _gim_mass_matrices(self.vector, np.ascontiguousarray(q, dtype=float))

    def end_effector(self, x) -> np.ndarray:
        out = np.zeros(2)
        gen.ff_end_effector(self.vector, *self._pos(x), out)
        return out

    def jacobian(self, x) -> np.ndarray:
        """d(end effector)/dx, (2, 5): base columns first."""
        out = np.zeros((2, N_POS))
        gen.ff_jacobian(self.vector, *self._pos(x), out)
        return out

    def generalized_jacobian(self, x) -> np.ndarray:
        """J*(x) (2, 2): end-effector velocity per joint rate at zero momentum."""
        J = self.jacobian(x)
        M = self.mass_matrix(x)
        return J[:, N_BASE:] - J[:, :N_BASE] @ np.linalg.solve(M[:N_BASE, :N_BASE],
                                                               M[:N_BASE, N_BASE:])

    def link2_point(self, x, point) -> tuple[np.ndarray, np.ndarray]:
        """Position (2,) and Jacobian (2, 5) of a point fixed in link 2 at
        ``point`` (link-2 frame, from joint 2)."""
        x = self._pos(x)
        px, py = as_vector("point", point, 2)
        pos = np.zeros(2)
        jac = np.zeros((2, N_POS))
        gen.ff_link2_point(self.vector, *x, px, py, pos)
        gen.ff_link2_point_jacobian(self.vector, *x, px, py, jac)
        return pos, jac
