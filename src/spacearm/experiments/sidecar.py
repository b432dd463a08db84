"""The part of ``spacearm reproduce`` that runs in a second process.

``python -m spacearm.experiments.sidecar NOMINAL UNCERTAIN OUT.json`` compiles
the NSMCTC kernel (which the main process then loads from numba's cache),
measures the cost per control step of every controller
(:mod:`spacearm.experiments.cost`) and runs a short Levenberg-Marquardt tuning
(:mod:`spacearm.experiments.tuning`) on the uncertain scenario, and writes
both as JSON.  Running it beside the experiments uses the machine's second
core for its compilation.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time

from spacearm.experiments.cost import cost_per_step
from spacearm.experiments.tuning import tune_nsmctc
from spacearm.scenarios import load_scenario, run
from spacearm.validation import SpacearmError

# serial: the single-run kernel is compiled already; the parallel one would
# cost more to compile than the whole tuning takes
TUNE = {"train": "sine", "test": "poly", "t_final": 5.0, "max_nfev": 15, "parallel": False}


def _exit_with_parent(period: float = 0.5) -> None:
    """End this process when the one that started it is gone (even killed with
    SIGKILL, which leaves it no chance to end its children)."""
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def main(argv: list[str] | None = None) -> int:
    nominal, uncertain, out = (argv if argv is not None else sys.argv[1:])[:3]
    _exit_with_parent()
    sc = load_scenario(nominal)
    run(sc, "nsmctc", t_final=0.01)  # compile the NSMCTC kernel for the main process
    cost = cost_per_step(sc)
    su = load_scenario(uncertain)
    try:
        res = tune_nsmctc(su, **TUNE)
        tune = {"scenario": su.name, **{k: TUNE[k] for k in ("train", "test", "max_nfev")},
                "t_final": TUNE["t_final"], "cost_before": res.cost_before,
                "cost_after": res.cost_after, "rmse_train_before": res.rmse_train_before,
                "rmse_train_after": res.rmse_train_after,
                "rmse_test_before": res.rmse_test_before,
                "rmse_test_after": res.rmse_test_after, "nfev": res.nfev,
                "failures": getattr(res, "failures", None)}
    except SpacearmError as exc:  # the untuned controller fails: say so in the report
        tune = {"scenario": su.name, "error": str(exc)}
    with open(out, "w") as fh:
        json.dump({"cost": cost, "tune": tune}, fh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
