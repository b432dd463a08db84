"""Any kinematic tree: the backends of the O(n) rigid-body algorithms.

* ``spatial``: any tree, on any base, by the 6-vector algorithms of
  :mod:`spacearm.models.spatial` (Featherstone's RNEA, CRBA, ABA; the
  manifold RK4 of a free-flying base);
* ``planar``: a tree whose bodies all move in the world's x-y plane
  (:func:`spacearm.models.planar.is_planar_layout`): the same dynamics on
  3-vectors (:mod:`spacearm.models.planar`), several times cheaper.

State ``(q (nq), v (nv))``.  The plant steps the whole tree (its base
included) under the joint torques; the model a controller holds is the
tree's own joint space on a fixed base (with gravity), or Umetani and
Yoshida's H*(q), C*(q, qd) at zero momentum on a floating base.

Both bundles carry the packed tree (:data:`TREE`: gravity, base DOF, then the
body table, then the base's neutral configuration) and a workspace: the
algorithms' rows, then the RK4 scratch and stage torques (plant) or the model
scratch and the full configuration (model).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from spacearm._jit import jit, view
from spacearm.disturbances import disturbed
from spacearm.layout import Layout
from spacearm.models import planar as pl
from spacearm.models import spatial as sp
from spacearm.models.backends import Backend

# the packed tree: gravity, base velocity DOF and configuration size, then the
# body table (nb x BODY_SIZE), then the base's neutral configuration
TREE = Layout("tree", head=(("gravity", 3), ("n_base", 1), ("nq_base", 1)))
TREE_HEAD, TREE_GRAVITY, TREE_NBASE, TREE_NQBASE = TREE.constants()


@jit(inline="always")
def stage_torques(tau, dist, t, dt, nb, taus):
    """``taus`` = (tau0, tau_half, tau1): the held joint torques ``tau`` net of
    the disturbance ``dist`` at RK4's three stage times t, t + dt/2, t + dt,
    with zeros on the ``nb`` base coordinates first."""
    tau0, tauh, tau1 = taus
    for k in range(nb):
        tau0[k] = 0.0
        tauh[k] = 0.0
        tau1[k] = 0.0
    disturbed(tau, dist, t, tau0, nb)
    disturbed(tau, dist, t + 0.5 * dt, tauh, nb)
    disturbed(tau, dist, t + dt, tau1, nb)


class TreePlant(NamedTuple):
    topo: np.ndarray     # (nb, TOPO_SIZE) int, spatial's layout
    params: np.ndarray   # TREE
    work: np.ndarray     # algorithm rows, RK4 scratch, three stage torques


class TreeModel(NamedTuple):
    topo: np.ndarray
    params: np.ndarray   # TREE
    work: np.ndarray     # algorithm rows, model scratch, full configuration


class PlanarPlant(NamedTuple):
    topo: np.ndarray
    params: np.ndarray
    work: np.ndarray


class PlanarModel(NamedTuple):
    topo: np.ndarray
    params: np.ndarray
    work: np.ndarray


@jit(inline="always")
def tree_views(topo, p, n, work):
    """A tree's packed parameters and scratch as the algorithms take them:
    (body table, gravity, base DOF, nv, nq, neutral base configuration,
    workspace W, floats of work used)."""
    nbod = topo.shape[0]
    nb = int(p[TREE_NBASE])
    nqb = int(p[TREE_NQBASE])
    nv = n + nb
    nq = n + nqb
    end = TREE_HEAD + nbod * sp.BODY_SIZE
    body = view(p[TREE_HEAD:end], (nbod, sp.BODY_SIZE))
    ws = (nbod + 1) * sp.W_SIZE
    W = view(work[0:ws], (nbod + 1, sp.W_SIZE))
    return body, p[TREE_GRAVITY:TREE_NBASE], nb, nv, nq, p[end:end + nqb], W, ws


@jit(inline="always")
def _rk4(rk4_fn, plant, x, t, dt, tau, dist):
    """RK4 of a tree plant (``rk4_fn``: the manifold RK4 of ``spatial.rk4_step``
    or ``planar.rk4_step``): the held joint torques net of the disturbance at
    the three stage times."""
    body, gravity, nb, nv, nq, _, W, ws = tree_views(plant.topo, plant.params, tau.shape[0],
                                                     plant.work)
    pw = plant.work
    rs = sp.rk4_scratch_size(nq, nv)
    scratch = pw[ws:ws + rs]
    tau0 = pw[ws + rs:ws + rs + nv]
    tauh = pw[ws + rs + nv:ws + rs + 2 * nv]
    tau1 = pw[ws + rs + 2 * nv:ws + rs + 3 * nv]
    stage_torques(tau, dist, t, dt, nb, (tau0, tauh, tau1))
    rk4_fn(plant.topo, body, gravity, (x[0:nq], x[nq:nq + nv]), (tau0, tauh, tau1), dt,
           (W, scratch))


@jit(inline="always")
def _torque(torque_fn, model, q, qd, a, vr, out):
    """``torque_fn`` (spatial's or planar's ``model_torque``) on the packed tree:
    the joints placed after the base's neutral configuration (H*, C* do not
    depend on the base pose)."""
    n = q.shape[0]
    body, gravity, nb, nv, nq, neutral, W, ws = tree_views(model.topo, model.params, n,
                                                           model.work)
    mw = model.work
    ms = sp.model_scratch_size(nv)
    scratch = mw[ws:ws + ms]
    qfull = mw[ws + ms:ws + ms + nq]
    for k in range(nq - n):
        qfull[k] = neutral[k]
    for k in range(n):
        qfull[nq - n + k] = q[k]
    torque_fn(model.topo, body, gravity, nb, (qfull, qd), (a, vr), (W, scratch), out)


def _on(algorithms):
    """The plant step and the model torque of a backend on ``algorithms``
    (:mod:`spacearm.models.spatial` or :mod:`spacearm.models.planar`)."""
    rk4_fn, torque_fn = algorithms.rk4_step, algorithms.model_torque

    @jit(inline="always")
    def step(plant, x, t, dt, tau, dist):
        _rk4(rk4_fn, plant, x, t, dt, tau, dist)

    @jit(inline="always")
    def torque(model, q, qd, a, vr, out):
        _torque(torque_fn, model, q, qd, a, vr, out)

    return step, torque


spatial_step, spatial_torque = _on(sp)
planar_step, planar_torque = _on(pl)


# ------------------------------------------------------------------ Python side

def pack(robot) -> np.ndarray:
    """Gravity, base DOF, the body table and the base's neutral configuration."""
    base = robot.base_type
    head = TREE.pack(0, gravity=robot.gravity, n_base=float(base.nv),
                     nq_base=float(base.nq))
    return np.concatenate([head, robot.tree.body.ravel(), robot.neutral()[:base.nq]])


def plant_work(robot) -> int:
    nbod = robot.tree.topo.shape[0]
    # the algorithms' rows, the RK4 scratch, three stage torques
    return (nbod + 1) * sp.W_SIZE + sp.rk4_scratch_size(robot.nq, robot.nv) + 3 * robot.nv


def model_work(robot) -> int:
    nbod = robot.tree.topo.shape[0]
    return (nbod + 1) * sp.W_SIZE + sp.model_scratch_size(robot.nv) + robot.nq


def _topology(robot) -> np.ndarray:
    return np.ascontiguousarray(robot.tree.topo)


PLANAR = Backend(
    name="planar tree", plant=PlanarPlant, model=PlanarModel, step=planar_step,
    torque=planar_torque, accepts=lambda robot: not robot.coupled and robot.moves_in_plane,
    plant_params=pack,
    plant_work=plant_work, model_params=pack, model_work=model_work, topology=_topology)

SPATIAL = Backend(
    name="spatial tree", plant=TreePlant, model=TreeModel, step=spatial_step,
    torque=spatial_torque, accepts=lambda robot: not robot.coupled, plant_params=pack,
    plant_work=plant_work, model_params=pack, model_work=model_work, topology=_topology)
