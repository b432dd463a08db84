"""The controller step alone, ns per step, of PD, CTC, SMC and NSMCTC (and NSMCTC's
options) on the paper's arm: issue 22 section 1.

Each configuration is first run for ``--t-final`` s along the paper's sine (its own
closed loop); its step is then timed over the states and references of that run
(``spacearm.experiments.cost._step_loop``: the controller step in compiled code, no
plant), in CPU time, best of ``--rounds`` rounds, every configuration once per round
in turn (interleaved, so that a change of the machine's load falls on all of them).

Run: ``python benchmarks/bench_nsmctc_step.py [scenario]``.  Figures from a loaded
machine are comparable with each other (one process, interleaved), not absolute.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from spacearm._jit import version
from spacearm.controllers.base import ControllerArrays
from spacearm.experiments import cost
from spacearm.scenarios import load_scenario, run

CONFIGS = (
    ("pd", "pd", {}),
    ("ctc", "ctc", {}),
    ("smc", "smc", {}),
    ("nsmctc", "nsmctc", {}),
    ("nsmctc libm=True", "nsmctc", {"libm": True}),
    ("nsmctc additive", "nsmctc", {"variant": "additive"}),
    ("nsmctc literal", "nsmctc", {"variant": "literal"}),
    ("nsmctc network=False", "nsmctc", {"network": False}),
    ("nsmctc no adaptation", "nsmctc", {"adapt_gains": False, "adapt_slope": False}),
    ("nsmctc nothing adapted, no network", "nsmctc",
     {"adapt_gains": False, "adapt_slope": False, "network": False}),
)


def step_loop(sc, ctrl, t_final: float):
    """(loop, model bundle, Y, R, fresh) to time ``ctrl``'s step alone over the
    states and references of a ``t_final`` s sine run of ``sc``: the cost loop
    of ``experiments.cost``, compiled; ``fresh()`` a new controller state."""
    r = run(sc, ctrl, trajectory="sine", t_final=t_final)
    Y = np.ascontiguousarray(np.hstack([r.q, r.qd]))
    R = np.ascontiguousarray(np.hstack([r.q_ref, r.qd_ref, r.qdd_ref]))
    m = ctrl.model
    loop = cost._step_loop(ctrl.code, m.backend.code, version())
    b = m.backend.model(np.ascontiguousarray(m.topology), m.model_params,
                        np.zeros(m.model_work_size()))

    def fresh():
        return ControllerArrays(ctrl.params_vector(), ctrl.initial_state(),
                                np.zeros(ctrl.work_size()), np.zeros(len(ctrl.log_names())))
    loop(fresh(), b, Y, R, np.zeros(Y.shape[1] // 2), 1)
    return loop, b, Y, R, fresh


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="paper")
    ap.add_argument("--t-final", type=float, default=1.0)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=10)
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    prep = {}
    for label, name, over in CONFIGS:
        prep[label] = step_loop(sc, sc.controller(name, **over), args.t_final)
    best = dict.fromkeys(prep, np.inf)
    for _ in range(args.rounds):
        for label, (loop, b, Y, R, fresh) in prep.items():
            c = fresh()
            tau = np.zeros(Y.shape[1] // 2)
            t0 = time.process_time()
            loop(c, b, Y, R, tau, args.reps)
            dt = time.process_time() - t0
            best[label] = min(best[label], dt / (args.reps * Y.shape[0]) * 1e9)
    ctc = best["ctc"]
    print(f"{'controller':24s} {'ns/step':>8s} {'x CTC':>6s}")
    for label, ns in best.items():
        print(f"{label:24s} {ns:8.1f} {ns / ctc:6.2f}")


if __name__ == "__main__":
    main()
