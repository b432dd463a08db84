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

import numpy as np

from spacearm._jit import jit, unique_cache_name, version
from spacearm.controllers import CONTROLLERS
from spacearm.controllers.base import ControllerArrays
from spacearm.scenarios import Scenario, run
from spacearm.simulation import kernel


@cache
def _step_loop(CTRL: int, MODEL: int, VERSION: int):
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


def warm_loops(sc: Scenario, names) -> None:
    """Compile (into numba's disk cache) the timing loop of each controller of
    ``names``, over a 10 ms run; nothing is timed."""
    for name in names:
        ctrl = sc.controller(name)
        r = run(sc, ctrl, trajectory="sine", t_final=0.01)
        Y = np.ascontiguousarray(np.hstack([r.q, r.qd]))
        R = np.ascontiguousarray(np.hstack([r.q_ref, r.qd_ref, r.qdd_ref]))
        model = ctrl.model
        loop = _step_loop(ctrl.code, model.backend.code, version())
        bundle = model.backend.model(np.ascontiguousarray(model.topology), model.model_params,
                                     np.zeros(model.model_work_size()))
        loop(ControllerArrays(ctrl.params_vector(), ctrl.initial_state(),
                              np.zeros(ctrl.work_size()), np.zeros(len(ctrl.log_names()))),
             bundle, Y, R, np.zeros(Y.shape[1] // 2), 1)


def cost_per_step(sc: Scenario, *, t_final: float = 2.0, repeats: int = 5,
                  names=None) -> dict:
    """ns per control step of the controllers ``names`` (default: every one
    in ``CONTROLLERS``), timed interleaved: each of the ``repeats`` rounds
    times every controller once, in turn, in this one process, so that a
    change of the machine's load between two moments falls on all of them."""
    prepared = {}
    for name in (CONTROLLERS if names is None else names):
        ctrl = sc.controller(name)
        r = run(sc, ctrl, trajectory="sine", t_final=t_final)
        Y = np.ascontiguousarray(np.hstack([r.q, r.qd]))
        R = np.ascontiguousarray(np.hstack([r.q_ref, r.qd_ref, r.qdd_ref]))
        model = ctrl.model
        loop = _step_loop(ctrl.code, model.backend.code, version())
        cp = ctrl.params_vector()
        bundle = model.backend.model(np.ascontiguousarray(model.topology), model.model_params,
                                     np.zeros(model.model_work_size()))

        def arrays(cs, cp=cp, ctrl=ctrl):
            return ControllerArrays(cp, cs, np.zeros(ctrl.work_size()),
                                    np.zeros(len(ctrl.log_names())))

        loop(arrays(ctrl.initial_state()), bundle, Y, R, np.zeros(Y.shape[1] // 2), 1)  # warm
        prepared[name] = (ctrl, loop, bundle, Y, R, arrays)
    best = dict.fromkeys(prepared, float("inf"))
    for _ in range(repeats):
        for name, (ctrl, loop, bundle, Y, R, arrays) in prepared.items():
            c = arrays(ctrl.initial_state())
            t0 = time.perf_counter()
            loop(c, bundle, Y, R, np.zeros(Y.shape[1] // 2), 1)
            best[name] = min(best[name], time.perf_counter() - t0)
    ns = {name: best[name] / prepared[name][3].shape[0] * 1e9 for name in prepared}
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

