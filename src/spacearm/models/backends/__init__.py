"""Plant backends: the compiled dynamics that run a :class:`~spacearm.models.Robot`.

Every plant is a Robot; a backend is how its dynamics run in the compiled
loop.  Each backend provides two things, each a ``NamedTuple`` of arrays that
numba types natively and a compiled function on it:

* the **plant**: one RK4 step of the state ``x`` under joint torques held over
  the step, ``step(plant, x, t, dt, tau, dist)`` (the disturbance T_d(t) acts
  inside every stage, paper eq. 2);
* the **model** a controller holds of a plant: ``torque(model, q, qd, a, vr,
  out)``, ``out = M(q) a + C(q, qd) vr + G(q)`` in joint space (for a floating
  base, Umetani and Yoshida's H*, C* at zero momentum).

Both bundles have the same three fields, ``(topo, params, work)``: the tree's
integer table, the packed parameters and the scratch, so that the kernel
builds either the same way.  Compiled code dispatches on the bundle's *class*
(:func:`plant_step`, :func:`model_torque`), at compile time: only the chosen
backend is typed and compiled into a kernel.

A Robot takes the first registered backend that accepts it (most specialised
first): the paper's two-link arm in closed form (sympy, fixed or planar
floating base), then any tree that moves in a plane (3-vector algorithms),
then any tree (6-vector spatial algorithms).  They give the same dynamics to
rounding (``tests/test_backends.py``); the user never picks one
(``Robot.using`` does, for tests and benchmarks).

Adding a backend is one file (its bundles, compiled step and torque, and a
:class:`Backend`) and one :func:`register` line in :mod:`spacearm.models`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
from numba.core.errors import TypingError
from numba.extending import overload

from spacearm._jit import chosen_call, literal_code, shared, version
from spacearm.validation import SpacearmError


@dataclass(frozen=True)
class Backend:
    """One way to run a Robot's dynamics in compiled code.

    Attributes
    ----------
    name : str
    plant, model : NamedTuple classes ``(topo, params, work)``
        The arrays of the plant and of a controller's model in compiled code.
    step : compiled ``step(plant, x, t, dt, tau, dist)``
        One RK4 step of ``x`` in place (``tau`` held; ``dist`` the disturbance
        vector, :data:`spacearm.disturbances.DISTURBANCE`).
    torque : compiled ``torque(model, q, qd, a, vr, out)``
        ``out = M a + C(q, qd) vr + G`` of the joint-space model.
    accepts : Robot -> bool
        Whether this backend runs the robot exactly.
    plant_params, model_params : Robot -> float array
        The robot packed for ``plant.params`` and ``model.params``.
    plant_work, model_work : Robot -> int
        Scratch floats of ``plant.work`` and ``model.work``.
    topology : Robot -> (B, 4) int array
        ``topo`` of both bundles.
    linked : tuple of :class:`spacearm._jit.Linked`
        The compiled functions its step and torque call through slots, not
        linked into the kernels; :meth:`prepare` compiles or loads them.
    prefetch : bool
        Whether an environment's batch step prefetches the next environment's
        rows (the trees': a body's parameters and workspace are hundreds of
        doubles; :data:`spacearm.simulation.kernel.PREFETCH_ROW`).
    """

    name: str
    plant: type
    model: type
    step: object
    torque: object
    accepts: Callable
    plant_params: Callable
    plant_work: Callable
    model_params: Callable
    model_work: Callable
    topology: Callable
    linked: tuple = ()
    prefetch: bool = False

    def prepare(self) -> None:
        """Compile or load :attr:`linked` (before compiled code that calls
        them runs: the kernels' factories call it)."""
        for fn in self.linked:
            fn.ready()

    @property
    def code(self) -> int:
        """Its index in the registry (the kernels' compile-time key)."""
        return code_of(self.name)


BACKENDS: dict[str, Backend] = {}


def register(backend: Backend) -> int:
    """Add a backend (after the ones registered before it: a Robot takes the
    first that accepts it); returns its code."""
    if not isinstance(backend, Backend):
        raise SpacearmError(f"register: expected a Backend, got {backend!r}")
    if backend.name in BACKENDS and BACKENDS[backend.name] is not backend:
        raise SpacearmError(f"register: the backend name {backend.name!r} is taken")
    BACKENDS.setdefault(backend.name, backend)
    return code_of(backend.name)


def code_of(name: str) -> int:
    try:
        return list(BACKENDS).index(name)
    except ValueError:
        raise SpacearmError(
            f"backend: expected one of {', '.join(BACKENDS)}, got {name!r}") from None


def by_code(code: int) -> Backend:
    return list(BACKENDS.values())[code]


def choose(robot) -> Backend:
    """The first registered backend that accepts ``robot``."""
    for backend in BACKENDS.values():
        if backend.accepts(robot):
            return backend
    raise SpacearmError(f"robot {robot.name!r}: no registered backend runs it")


def _of_class(cls, role: str) -> Backend:
    for backend in BACKENDS.values():
        if getattr(backend, role) is cls:
            return backend
    raise TypingError(f"{role}: no registered backend has the bundle class {cls!r}")


def _bundle_class(bundle, role: str):
    cls = getattr(bundle, "instance_class", None)
    if cls is None:
        raise TypingError(f"{role}: expected a backend's {role} bundle, got {bundle}")
    return cls


# ------------------------------------------------------------------ compiled dispatch

def plant_step(plant, x, t, dt, tau, dist):
    """One RK4 step of ``plant`` (a backend's plant bundle) in place on ``x``
    (compiled code only).

    Written into each kernel (numba's inlining), not shared: shared, the
    paper arm's step was 45 ns (9 %) slower, and what it inlines is small
    (the RK4 stages around calls of the closed form or of the tree's
    ``rk4_step``, compiled once each)."""
    raise NotImplementedError("plant_step runs in compiled code only")


@overload(plant_step, inline="always")
def _plant_step(plant, x, t, dt, tau, dist):
    step = _of_class(_bundle_class(plant, "plant"), "plant").step

    def impl(plant, x, t, dt, tau, dist):
        step(plant, x, t, dt, tau, dist)
    return impl


def _choose_model(model, q, qd, a, vr, out):
    backend = _of_class(_bundle_class(model, "model"), "model")
    return _model_call(backend.code, version())


model_torque = chosen_call(_choose_model, 6, 0)
model_torque.__doc__ = """model_torque(model, q, qd, a, vr, out): ``out = M(q) a + C(q, qd) vr +
G(q)`` of a controller's joint-space model (a backend's model bundle;
compiled code only).  ``q``, ``qd``: the joints only.

Compiled once per backend as a function of its own
(:func:`spacearm._jit.shared`) that every controller using it inlines."""


@cache
def _model_call(CODE: int, VERSION: int):
    # the closure holds integers only: numba keys a cached closure on the
    # values it captures, and a captured dispatcher pickles differently in
    # every process (the cache would never hit); the backend's torque is
    # looked up when the call is typed (:func:`_backend_torque`)
    def call(model, q, qd, a, vr, out):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return
        _backend_torque(CODE, model, q, qd, a, vr, out)
    return shared(call, "model", CODE)


def _backend_torque(code, model, q, qd, a, vr, out):
    raise NotImplementedError("_backend_torque runs in compiled code only")


@overload(_backend_torque, inline="always")
def _backend_torque_impl(code, model, q, qd, a, vr, out):
    torque = by_code(literal_code(code, "model")).torque

    def impl(code, model, q, qd, a, vr, out):
        torque(model, q, qd, a, vr, out)
    return impl


NO_TOPOLOGY = np.zeros((1, 4), dtype=np.int64)


__all__ = ["BACKENDS", "NO_TOPOLOGY", "Backend", "by_code", "choose", "code_of",
           "model_torque", "plant_step", "register"]
