"""The part of ``spacearm reproduce`` that runs in a second process.

``python -m spacearm.experiments.sidecar NOMINAL UNCERTAIN OUT.json [PARENT_PID]`` (``OUT.json``
``-``: read the path from the first line of stdin, after the imports) compiles
the NSMCTC kernel (which the main process then loads from numba's cache),
runs a short Levenberg-Marquardt tuning
(:mod:`spacearm.experiments.tuning`) on the uncertain scenario, makes the
tuned run and draws it (lm_tuned.png), runs the sample-time sweep and the
exact-model re-test of global asymptotic stability
(:mod:`spacearm.experiments.runs`), measures the cost per control step of
every controller of ``cost.SECOND_PROCESS``, interleaved
(:mod:`spacearm.experiments.cost`), and writes them as JSON.  Running it
beside the experiments uses the machine's second core.
"""

from __future__ import annotations

import gc
import json
import sys
import time
from pathlib import Path

from spacearm.experiments.cost import SECOND_PROCESS, cost_per_step
from spacearm.experiments.runs import (
    UNTUNED,
    execute,
    gas_specs,
    gas_tables,
    sweep_specs,
    sweep_table,
)
from spacearm.experiments.tuning import tune_nsmctc
from spacearm.output import exit_with_parent
from spacearm.scenarios import load_scenario, run
from spacearm.validation import SpacearmError

# 2 s at 0.1 ms: 20 000 samples per run, 25 runs per Jacobian, in batches on
# both cores (one kernel serves single runs and batches)
TUNE = {"train": "sine", "test": "poly", "t_final": 2.0, "max_nfev": 8, "parallel": True}


def main(argv: list[str] | None = None) -> int:
    args = argv if argv is not None else sys.argv[1:]
    nominal, uncertain, out = args[:3]
    exit_with_parent(int(args[3]) if len(args) > 3 else None)
    if out == "-":   # started early: the output path comes on stdin, or nothing does
        out = sys.stdin.readline().strip()
        if not out:
            return 0
    sc = load_scenario(nominal)
    run(sc, "nsmctc", t_final=0.01)  # compile the NSMCTC kernel for the main process
    su = load_scenario(uncertain)  # claims.TUNE_ROLE
    try:
        res = tune_nsmctc(su, **TUNE, start=UNTUNED, stiff=True)   # from Fig. 6's start
        tune = {"scenario": su.name, **{k: TUNE[k] for k in ("train", "test", "max_nfev")},
                "t_final": TUNE["t_final"], "cost_before": res.cost_before,
                "cost_after": res.cost_after, "rmse_train_before": res.rmse_train_before,
                "rmse_train_after": res.rmse_train_after,
                "rmse_test_before": res.rmse_test_before,
                "rmse_test_after": res.rmse_test_after,
                "rmse_test_stiff": res.rmse_test_stiff, "start": {
                    k: list(v) for k, v in UNTUNED.items()}, "nfev": res.nfev,
                "failures": getattr(res, "failures", None),
                "tuned": {k: list(getattr(res.controller, k))
                          for k in ("kp", "kd", "lam1", "lam2", "w0")}}
    except SpacearmError as exc:  # the untuned controller fails: say so in the report
        tune = {"scenario": su.name, "error": str(exc)}
    scs = {"paper": sc, "paper-uncertain": su}
    # the figures of the runs made here: the main process is still drawing its own
    from spacearm import plots
    from spacearm.experiments.claims import tuned_spec
    from spacearm.experiments.paper import SWEEP_FIGURE, _figures, _sweep_figure

    tuned = None
    spec = tuned_spec(tune)
    if spec is not None:   # NSMCTC from what LM found, run and drawn here
        t0 = time.perf_counter()
        made = execute(scs, [spec], progress=lambda line: None)
        seconds = time.perf_counter() - t0
        _figures(made, None, Path(out).parent, late=True, drawn=(SWEEP_FIGURE,))
        tuned = {"metrics": made[spec.key].metrics, "seconds": seconds}
    runs = execute(scs, sweep_specs(scs) + gas_specs(readings=True), progress=lambda line: None)
    sweep = sweep_table(runs)
    plots.save(_sweep_figure(sweep), Path(out).parent / SWEEP_FIGURE)
    # last: by now the main process has compiled the other controllers' loops
    cost = cost_per_step(sc, names=SECOND_PROCESS)
    with open(out, "w") as fh:
        json.dump({"cost": cost, "tune": tune, "sweep": sweep, "gas": gas_tables(runs),
                   "tuned": tuned}, fh)
    return 0


if __name__ == "__main__":
    code = main()
    gc.freeze()   # a quick exit, as the CLI's (spacearm.cli.console)
    raise SystemExit(code)
