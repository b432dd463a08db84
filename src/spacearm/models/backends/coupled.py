"""Coupled mimic joints: the backend of a tree whose mimic joints follow the
joint they mimic (``Robot.from_urdf(..., mimic="couple")``).

The full tree has ``nvf`` velocity coordinates; the robot's own are the base
and the independent joints (``nv``).  A mimic joint follows its parent,
q_j = k q_p + b, so the full configuration, velocity and acceleration are

    q_f = G q + b,   v_f = G v,   a_f = G a

with G (nvf x nv) constant: one entry per row, 1 for the base and the
independent joints, the multiplier k for a mimic joint.  Since G does not
depend on q, the constraint brings no velocity product (G' = 0) and the
Lagrangian of the coupled system is the full one at (G q + b, G v):

    M_c(q) = G^T M(q_f) G,   b_c(q, v) = G^T b(q_f, G v),   tau_c = G^T tau_f,

the forces of a coupled joint being the sum of its own and of those that
follow it (each times its multiplier).  The plant runs the full tree's CRBA
and RNEA and solves M_c a = tau - b_c (Cholesky) in each RK4 stage, on the
same manifold chart as :func:`spacearm.models.spatial.rk4_step` for a free
base.  The controller's model is the full tree's joint-space model (M, C
Christoffel, G, or H*, C* on a floating base) projected the same way:
tau = G_j^T tau_f(G_j q + b, G_j qd, G_j a, G_j vr), exact because each term
is linear in (a, vr) and bilinear in qd (G_j the joint block of G).

Packed after the tree (:data:`spacearm.models.backends.tree.TREE`, body
table, neutral base configuration): :data:`COUPLING` (nvf), then for each
full velocity coordinate its column in G and its entry, then the mimic
offsets b of the tree's joints.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from spacearm._jit import jit, view
from spacearm.layout import Layout
from spacearm.models import spatial as sp
from spacearm.models.backends import Backend
from spacearm.models.backends import tree as tr

COUPLING = Layout("coupling", head=(("nvf", 1),))
COUPLING_HEAD, C_NVF = COUPLING.constants()


class CoupledPlant(NamedTuple):
    topo: np.ndarray
    params: np.ndarray   # TREE, COUPLING, columns, entries, offsets
    work: np.ndarray     # algorithm rows, RK4 scratch, stage scratch, three stage torques


class CoupledModel(NamedTuple):
    topo: np.ndarray
    params: np.ndarray
    work: np.ndarray     # algorithm rows, model scratch, full q, qd, a, vr, torque


class Coupling(NamedTuple):
    """The coupling G of a coupled tree, as packed after the tree (:data:`COUPLING`)."""

    nb: int              # the base's velocity DOF
    nqb: int             # the base's configuration size
    cols: np.ndarray     # (nvf,) the column in G of each full velocity coordinate
    gains: np.ndarray    # (nvf,) its entry in G
    offs: np.ndarray     # (nvf - nb,) the mimic offsets b of the tree's joints


class AccelWork(NamedTuple):
    """The buffers of :func:`coupled_accel` (floats of :func:`stage_size`, and
    the full tree's workspace)."""

    W: np.ndarray        # the full tree's workspace (kinematics at q_f afterwards)
    qf: np.ndarray       # full configuration
    vf: np.ndarray       # full velocity
    zacc: np.ndarray     # zero acceleration
    bf: np.ndarray       # full bias forces
    H: np.ndarray        # (nvf, nvf) full mass matrix
    Mr: np.ndarray       # (nv, nv) coupled mass matrix, then its Cholesky factor


@jit(inline="always")
def coupling_views(topo, p):
    """(body, gravity, nvf, :class:`Coupling`) of the packed parameters ``p``."""
    nbod = topo.shape[0]
    nb = int(p[tr.TREE_NBASE])
    nqb = int(p[tr.TREE_NQBASE])
    end = tr.TREE_HEAD + nbod * sp.BODY_SIZE
    body = view(p[tr.TREE_HEAD:end], (nbod, sp.BODY_SIZE))
    c0 = end + nqb
    nvf = int(p[c0 + C_NVF])
    cols = p[c0 + COUPLING_HEAD:c0 + COUPLING_HEAD + nvf]
    gains = p[c0 + COUPLING_HEAD + nvf:c0 + COUPLING_HEAD + 2 * nvf]
    offs = p[c0 + COUPLING_HEAD + 2 * nvf:c0 + COUPLING_HEAD + 3 * nvf - nb]
    return body, p[tr.TREE_GRAVITY:tr.TREE_NBASE], nvf, Coupling(nb, nqb, cols, gains, offs)


@jit(nrt=False, forceinline=False)
def coupled_accel(topo, body, gravity, coupling, state, tau, work, out):
    """out = M_c^-1 (tau - b_c) at the robot's ``state`` = (q, v) (see the
    module's notes), ``coupling`` a :class:`Coupling`, ``work`` an
    :class:`AccelWork`; ``work.W`` holds the full tree's kinematics at q_f
    afterwards."""
    nb, nqb, cols, gains, offs = coupling
    q, v = state
    W, qf, vf, zacc, bf, H, Mr = work
    nvf = vf.shape[0]
    nvr = v.shape[0]
    for k in range(nqb):
        qf[k] = q[k]
    for i in range(nb, nvf):
        c = int(cols[i])
        qf[nqb - nb + i] = gains[i] * q[nqb - nb + c] + offs[i - nb]
    for i in range(nvf):
        vf[i] = gains[i] * v[int(cols[i])]
        zacc[i] = 0.0
    sp.crba(topo, body, qf, W, H)
    sp.rnea(topo, body, gravity, qf, vf, zacc, W, bf)
    for r in range(nvr):
        out[r] = tau[r]
        for c in range(nvr):
            Mr[r, c] = 0.0
    for i in range(nvf):
        ci = int(cols[i])
        out[ci] -= gains[i] * bf[i]
        for j in range(nvf):
            Mr[ci, int(cols[j])] += gains[i] * gains[j] * H[i, j]
    # Cholesky of M_c in place (lower triangle), then the two triangular solves
    for j in range(nvr):
        d = Mr[j, j]
        for k in range(j):
            d -= Mr[j, k] * Mr[j, k]
        Mr[j, j] = math.sqrt(d) if d > 0.0 else np.nan
        for i in range(j + 1, nvr):
            s = Mr[i, j]
            for k in range(j):
                s -= Mr[i, k] * Mr[j, k]
            Mr[i, j] = s / Mr[j, j]
    for i in range(nvr):
        s = out[i]
        for k in range(i):
            s -= Mr[i, k] * out[k]
        out[i] = s / Mr[i, i]
    for i in range(nvr - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, nvr):
            s -= Mr[k, i] * out[k]
        out[i] = s / Mr[i, i]


@jit(inline="always")
def stage_size(nqf, nvf, nvr):
    """Floats of :func:`coupled_accel`'s buffers: q_f, v_f, a_f = 0, b_f, H, M_c."""
    return nqf + 3 * nvf + nvf * nvf + nvr * nvr


@jit(nrt=False, forceinline=False)
def coupled_rk4_step(topo, body, gravity, coupling, state, taus, dt, work):
    """One RK4 step of the coupled robot's ``state`` = (q, v) in place, as
    :func:`spacearm.models.spatial.rk4_step` (a free base on its chart):
    ``coupling`` a :class:`Coupling`, ``taus`` = (tau0, tau_half, tau1),
    ``work`` = (W, scratch, stage), ``stage`` the :func:`stage_size` floats of
    :func:`coupled_accel`."""
    nb, nqb, cols = coupling.nb, coupling.nqb, coupling.cols
    q, v = state
    tau0, tauh, tau1 = taus
    W, scratch, stage = work
    nq = q.shape[0]
    nv = v.shape[0]
    nvf = cols.shape[0]
    nqf = nvf + nqb - nb
    free = topo[sp.ROOT, sp.T_JTYPE] == sp.J_FREE
    sc = scratch
    YK, VK, KY, KV, QK = sp._rk4_offsets(nv)
    qf = stage[0:nqf]
    vf = stage[nqf:nqf + nvf]
    zacc = stage[nqf + nvf:nqf + 2 * nvf]
    bf = stage[nqf + 2 * nvf:nqf + 3 * nvf]
    H = view(stage[nqf + 3 * nvf:nqf + 3 * nvf + nvf * nvf], (nvf, nvf))
    o = nqf + 3 * nvf + nvf * nvf
    Mr = view(stage[o:o + nv * nv], (nv, nv))
    buffers = AccelWork(W, qf, vf, zacc, bf, H, Mr)
    sp._chart_start(free, q, sc, nq, nv)
    for s in range(4):
        sp._stage_point(sc, v, s, dt, nv)
        sp._chart_to_q(free, q, sc, YK, nq, nv, QK)
        tau = tau0 if s == 0 else (tauh if s < 3 else tau1)
        coupled_accel(topo, body, gravity, coupling, (sc[QK:QK + nq], sc[VK:VK + nv]), tau,
                      buffers, sc[KV + s * nv:KV + (s + 1) * nv])
        sp._chart_rates(free, W, sc, YK, VK, nv, KY + s * nv)
    sp._rk4_finish(free, q, v, sc, dt, nq, nv)


@jit(inline="always")
def coupled_step(plant, x, t, dt, tau, dist):
    """The kernel's plant step: RK4 under the held joint torques net of the
    disturbance at the three stage times."""
    body, gravity, nvf, coupling = coupling_views(plant.topo, plant.params)
    nb, nqb = coupling.nb, coupling.nqb
    n = tau.shape[0]
    nv = n + nb
    nq = n + nqb
    nqf = nvf + nqb - nb
    nbod = plant.topo.shape[0]
    pw = plant.work
    ws = (nbod + 1) * sp.W_SIZE
    W = view(pw[0:ws], (nbod + 1, sp.W_SIZE))
    rs = sp.rk4_scratch_size(nq, nv)
    ss = stage_size(nqf, nvf, nv)
    scratch = pw[ws:ws + rs]
    stage = pw[ws + rs:ws + rs + ss]
    o = ws + rs + ss
    tau0 = pw[o:o + nv]
    tauh = pw[o + nv:o + 2 * nv]
    tau1 = pw[o + 2 * nv:o + 3 * nv]
    tr.stage_torques(tau, dist, t, dt, nb, (tau0, tauh, tau1))
    coupled_rk4_step(plant.topo, body, gravity, coupling, (x[0:nq], x[nq:nq + nv]),
                     (tau0, tauh, tau1), dt, (W, scratch, stage))


@jit(inline="always")
def coupled_torque(model, q, qd, a, vr, out):
    """G_j^T tau_f(G_j q + b, G_j qd, G_j a, G_j vr) (see the module's notes)."""
    body, gravity, nvf, coupling = coupling_views(model.topo, model.params)
    nb, nqb, cols, gains, offs = coupling
    nf = nvf - nb
    nqf = nf + nqb
    nbod = model.topo.shape[0]
    mw = model.work
    ws = (nbod + 1) * sp.W_SIZE
    W = view(mw[0:ws], (nbod + 1, sp.W_SIZE))
    ms = sp.model_scratch_size(nvf)
    scratch = mw[ws:ws + ms]
    o = ws + ms
    qfull = mw[o:o + nqf]
    qdf = mw[o + nqf:o + nqf + nf]
    af = mw[o + nqf + nf:o + nqf + 2 * nf]
    vrf = mw[o + nqf + 2 * nf:o + nqf + 3 * nf]
    outf = mw[o + nqf + 3 * nf:o + nqf + 4 * nf]
    neutral = model.params[tr.TREE_HEAD + nbod * sp.BODY_SIZE:
                           tr.TREE_HEAD + nbod * sp.BODY_SIZE + nqb]
    for k in range(nqb):
        qfull[k] = neutral[k]
    for j in range(nf):
        c = int(cols[nb + j]) - nb
        g = gains[nb + j]
        qfull[nqb + j] = g * q[c] + offs[j]
        qdf[j] = g * qd[c]
        af[j] = g * a[c]
        vrf[j] = g * vr[c]
    sp.model_torque(model.topo, body, gravity, nb, (qfull, qdf), (af, vrf), (W, scratch), outf)
    for c in range(out.shape[0]):
        out[c] = 0.0
    for j in range(nf):
        out[int(cols[nb + j]) - nb] += gains[nb + j] * outf[j]


# ------------------------------------------------------------------ Python side

def pack(robot) -> np.ndarray:
    """The tree's packing, then the coupling: nvf, columns, entries, offsets."""
    G = robot.coupling
    nvf = G.shape[0]
    cols = np.argmax(np.abs(G), axis=1)
    gains = G[np.arange(nvf), cols]
    return np.concatenate([tr.pack(robot), COUPLING.pack(0, nvf=float(nvf)),
                           cols.astype(float), gains, robot.tree.mimic.offset])


def plant_work(robot) -> int:
    nbod = robot.tree.topo.shape[0]
    nvf = robot.tree.nv
    return ((nbod + 1) * sp.W_SIZE + sp.rk4_scratch_size(robot.nq, robot.nv)
            + robot.tree.nq + 3 * nvf + nvf * nvf + robot.nv * robot.nv + 3 * robot.nv)


def model_work(robot) -> int:
    nbod = robot.tree.topo.shape[0]
    nf = robot.tree.nv - robot.n_base
    return ((nbod + 1) * sp.W_SIZE + sp.model_scratch_size(robot.tree.nv) + robot.tree.nq
            + 4 * nf)


def step_robot(robot, q, v, tau, dt: float, n: int):
    """``n`` RK4 steps of a coupled robot under generalized forces ``tau``
    (:meth:`spacearm.models.Robot.step`)."""
    params = pack(robot)
    body, gravity, nvf, coupling = coupling_views(robot.tree.topo, params)
    nbod = robot.tree.topo.shape[0]
    W = np.zeros((nbod + 1, sp.W_SIZE))
    scratch = np.zeros(sp.rk4_scratch_size(robot.nq, robot.nv))
    stage = np.zeros(stage_size(robot.tree.nq, nvf, robot.nv))
    tau = np.ascontiguousarray(tau, dtype=float)
    for _ in range(n):
        coupled_rk4_step(robot.tree.topo, body, gravity, coupling, (q, v), (tau, tau, tau), dt,
                         (W, scratch, stage))
    return q, v


def _topology(robot) -> np.ndarray:
    return np.ascontiguousarray(robot.tree.topo)


COUPLED = Backend(
    name="coupled tree", plant=CoupledPlant, model=CoupledModel, step=coupled_step,
    torque=coupled_torque, accepts=lambda robot: robot.coupled, plant_params=pack,
    plant_work=plant_work, model_params=pack, model_work=model_work, topology=_topology,
    prefetch=True)
