"""Cost of one control step of each controller in the compiled kernel.

The controller's step (model evaluation, law, adaptation) is called in a
compiled loop over the measured states and references of a real run at
the scenario's sample time, exactly as the simulator calls it, but without the
plant; the best of ``repeats`` loops divided by the number of samples is its
cost per step.  A 2 s run (20 000 samples at the paper's 0.1 ms) gives loops
of 0.2 to 20 ms, long against the timer's resolution and short enough that
the measurement costs ``spacearm reproduce`` a fraction of a second.
"""

from __future__ import annotations

import platform
import time
from functools import cache
from typing import NamedTuple

import numpy as np

from spacearm._jit import jit, unique_cache_name, version
from spacearm.controllers import CONTROLLERS
from spacearm.controllers.base import ControllerArrays
from spacearm.scenarios import Scenario, run
from spacearm.simulation import kernel


def _step_loop(CTRL: int, MODEL: int, VERSION: int):
    kernel.prepare(MODEL, MODEL)   # what the model calls through slots
    return _make_step_loop(CTRL, MODEL, VERSION)


@cache
def _make_step_loop(CTRL: int, MODEL: int, VERSION: int):
    def loop(c, model, Y, R, tau, reps):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return 0.0
        acc = 0.0
        for _ in range(reps):
            for k in range(Y.shape[0]):
                kernel.controller_step(CTRL, c, model, k * 1e-3, Y[k], R[k], tau)
                acc += tau[J1]
        return acc

    # without reference counting, as the simulator's kernels: a counted loop
    # pays atomic updates of the row views Y[k], R[k] that it does not
    return jit(unique_cache_name(loop, CTRL, MODEL), nrt=False)


J1 = 0   # the first joint (the loop's checksum: its use keeps the steps alive)


# the controllers whose cost ``spacearm reproduce``'s second process measures:
# all of them, interleaved in that one process (at the end of its work; the
# main process compiles the loops of the others first, :func:`warm_loops`, so
# that a cold start compiles them beside the second process's work)
SECOND_PROCESS = tuple(CONTROLLERS)


class StepLoop(NamedTuple):
    """A controller's compiled step loop and what it runs over: the model
    bundle, the states ``Y`` and references ``R`` of a sine run."""
    ctrl: object
    loop: object
    model: object
    Y: np.ndarray
    R: np.ndarray

    def arrays(self, state=None, work_fill: float = 0.0) -> ControllerArrays:
        """Fresh controller arrays: ``state`` (default the initial one), scratch
        filled with ``work_fill``, a zero log."""
        c = self.ctrl
        return ControllerArrays(c.params_vector(), c.initial_state() if state is None else state,
                                np.full(c.work_size(), work_fill), np.zeros(len(c.log_names())))

    def run(self, c: ControllerArrays, tau: np.ndarray | None = None, reps: int = 1) -> float:
        """Call the step over every row, ``reps`` times; the checksum."""
        tau = np.zeros(self.Y.shape[1] // 2) if tau is None else tau
        return self.loop(c, self.model, self.Y, self.R, tau, reps)


def step_loop(sc: Scenario, ctrl, t_final: float) -> StepLoop:
    """``ctrl``'s step loop over the states and references of a ``t_final`` s
    sine run of ``sc`` (its own closed loop), compiled and called once."""
    r = run(sc, ctrl, trajectory="sine", t_final=t_final)
    Y = np.ascontiguousarray(np.hstack([r.q, r.qd]))
    R = np.ascontiguousarray(np.hstack([r.q_ref, r.qd_ref, r.qdd_ref]))
    m = ctrl.model
    loop = _step_loop(ctrl.code, m.backend.code, version())
    bundle = m.backend.model(np.ascontiguousarray(m.topology), m.model_params,
                             np.zeros(m.model_work_size()))
    prepared = StepLoop(ctrl, loop, bundle, Y, R)
    prepared.run(prepared.arrays())   # compiled (or loaded) and warm
    return prepared


def warm_loops(sc: Scenario, names) -> None:
    """Compile (into numba's disk cache) the timing loop of each controller of
    ``names``, over a 10 ms run; nothing is timed."""
    for name in names:
        step_loop(sc, sc.controller(name), 0.01)


def cost_per_step(sc: Scenario, *, t_final: float = 2.0, repeats: int = 5,
                  names=None) -> dict:
    """ns per control step of the controllers ``names`` (default: every one
    in ``CONTROLLERS``), timed interleaved: each of the ``repeats`` rounds
    times every controller once, in turn, in this one process, so that a
    change of the machine's load between two moments falls on all of them."""
    prepared = {name: step_loop(sc, sc.controller(name), t_final)
                for name in (CONTROLLERS if names is None else names)}
    best = dict.fromkeys(prepared, float("inf"))
    for _ in range(repeats):
        for name, p in prepared.items():
            c, tau = p.arrays(), np.zeros(p.Y.shape[1] // 2)
            t0 = time.perf_counter()
            p.run(c, tau)
            best[name] = min(best[name], time.perf_counter() - t0)
    ns = {name: best[name] / prepared[name].Y.shape[0] * 1e9 for name in prepared}
    return {
        "ns_per_step": ns,
        "samples": int(round(t_final / sc.sample_time)) + 1,
        "sample_time": sc.sample_time,
        "method": (f"the compiled step of each controller called over the measured states and "
                   f"references of a {t_final:g} s run (best of {repeats} rounds, the "
                   f"controllers timed in turn within each round, in one process), as the "
                   f"simulator calls it, without the plant; {platform.machine()}, "
                   f"Python {platform.python_version()}"),
    }

