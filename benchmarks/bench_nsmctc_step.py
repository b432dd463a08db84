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

from spacearm.experiments import cost
from spacearm.scenarios import load_scenario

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
        prep[label] = cost.step_loop(sc, sc.controller(name, **over), args.t_final)
    best = dict.fromkeys(prep, np.inf)
    for _ in range(args.rounds):
        for label, p in prep.items():
            c, tau = p.arrays(), np.zeros(p.Y.shape[1] // 2)
            t0 = time.process_time()
            p.run(c, tau, args.reps)
            dt = time.process_time() - t0
            best[label] = min(best[label], dt / (args.reps * p.Y.shape[0]) * 1e9)
    ctc = best["ctc"]
    print(f"{'controller':24s} {'ns/step':>8s} {'x CTC':>6s}")
    for label, ns in best.items():
        print(f"{label:24s} {ns:8.1f} {ns / ctc:6.2f}")


if __name__ == "__main__":
    main()
