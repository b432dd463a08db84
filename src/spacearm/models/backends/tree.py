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
from numba import typeof, types

from spacearm._jit import Linked, jit, linked_call, unique_cache_name, version, view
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


_I2 = np.zeros((1, 1), dtype=np.int64)
_F1 = np.zeros(1)
_F1T = types.Array(types.float64, 1, "C")


def _bodies(VERSION: int):
    """The plant steps and model torques of both algorithm sets, each a
    function of its own (closures over the source version only, so that
    their cache entries are checked against every file they inline)."""
    def spatial_plant_step(plant, x, t, dt, tau, dist):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return
        _rk4(sp.rk4_step, plant, x, t, dt, tau, dist)

    def spatial_model_torque(model, q, qd, a, vr, out):
        if VERSION < 0:
            return
        _torque(sp.model_torque, model, q, qd, a, vr, out)

    def planar_plant_step(plant, x, t, dt, tau, dist):
        if VERSION < 0:
            return
        _rk4(pl.rk4_step, plant, x, t, dt, tau, dist)

    def planar_model_torque(model, q, qd, a, vr, out):
        if VERSION < 0:
            return
        _torque(pl.model_torque, model, q, qd, a, vr, out)

    return {
        "spatial": tuple(jit(unique_cache_name(fn, "linked"), nrt=False, forceinline=False)
                         for fn in (spatial_plant_step, spatial_model_torque)),
        "planar": tuple(jit(unique_cache_name(fn, "linked"), nrt=False, forceinline=False)
                        for fn in (planar_plant_step, planar_model_torque))}


_BODIES = _bodies(version())


def _on(name, plant_cls, model_cls):
    """The plant step and the model torque of a backend on the algorithms
    ``name`` (:mod:`spacearm.models.spatial` or :mod:`spacearm.models.planar`).

    Each is compiled once, as a function of its own, and the kernels call it
    through a slot (:class:`spacearm._jit.Linked`): its code (RK4 of the ABA,
    RNEA, CRBA) is never linked into theirs, so a tree's dynamics are
    optimised and code-generated once for every kernel (every controller,
    the run and the step kernels) instead of once per layer of each.  The
    types are those the kernels' bundles have (contiguous views)."""
    step_body, torque_body = _BODIES[name]
    plant_t = typeof(plant_cls(_I2, _F1, _F1))
    model_t = typeof(model_cls(_I2, _F1, _F1))
    linked = (Linked(step_body, (plant_t, _F1T, types.float64, types.float64, _F1T, _F1T),
                     f"{name}.plant_step"),
              Linked(torque_body, (model_t,) + (_F1T,) * 5, f"{name}.model_torque"))
    step_call, torque_call = linked_call(linked[0]), linked_call(linked[1])

    @jit(inline="always")
    def step(plant, x, t, dt, tau, dist):
        step_call(plant, x, t, dt, tau, dist)

    @jit(inline="always")
    def torque(model, q, qd, a, vr, out):
        torque_call(model, q, qd, a, vr, out)

    return step, torque, linked


spatial_step, spatial_torque, SPATIAL_LINKED = _on("spatial", TreePlant, TreeModel)
planar_step, planar_torque, PLANAR_LINKED = _on("planar", PlanarPlant, PlanarModel)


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
    plant_work=plant_work, model_params=pack, model_work=model_work, topology=_topology,
    linked=PLANAR_LINKED, prefetch=True)

SPATIAL = Backend(
    name="spatial tree", plant=TreePlant, model=TreeModel, step=spatial_step,
    torque=spatial_torque, accepts=lambda robot: not robot.coupled, plant_params=pack,
    plant_work=plant_work, model_params=pack, model_work=model_work, topology=_topology,
    linked=SPATIAL_LINKED, prefetch=True)
