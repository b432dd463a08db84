"""Cost per control step of PD, CTC, SMC and NSMCTC in the compiled kernel.

For each controller (the paper scenario's gains, nominal plant, sine
disturbance, paper's sine reference), time a 10 s run at 1 kHz (10 000 control
samples, one RK4 step each) through ``spacearm.simulate``, warm, best of
``--repeat``.  The fixed cost of a call (validation, packing, reference
evaluation, result wrapping) is measured by the same call over one sample
and removed, so that

    ns/step = (t(10 s run) - t(1-sample run)) / 10 000

is the kernel's time per control sample: sensor + control law + actuator +
one RK4 step of the plant (+ logging).  PD (no model, a few multiplications)
is the baseline: a controller's own cost is its ns/step minus PD's, i.e. what
the law adds over the cheapest one: the model terms M, C, G (CTC, SMC,
NSMCTC), the sliding terms, the network and the adaptation (NSMCTC).

Two logging settings: ``log=none`` (only the first and last samples are
logged: the cost of the computation) and ``log=all`` (every sample logged:
what ``spacearm simulate`` does).

Prints a table and writes it to ``benchmarks/results/controllers.json``
(``--json`` to change).  Run: ``python benchmarks/bench_controllers.py``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from spacearm import simulate
from spacearm.scenarios import load_scenario

NAMES = ("pd", "ctc", "smc", "nsmctc")
T_FINAL = 10.0
HERE = Path(__file__).resolve().parent


def best(fn, n: int) -> float:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.processor()
            or platform.machine(), "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=50, help="best of N runs")
    ap.add_argument("--json", default=str(HERE / "results" / "controllers.json"),
                    help="where to write the table (default: %(default)s)")
    args = ap.parse_args(argv)

    sc = load_scenario("paper")
    ts = sc.sample_time
    n_steps = int(round(T_FINAL / ts))
    ref = sc.reference()
    mach = machine()
    print(f"machine: {mach['platform']}, {mach['processor']}, {mach['cpu_count']} CPUs, "
          f"Python {mach['python']}")
    print(f"per control step, {T_FINAL:g} s at {1 / ts:g} Hz ({n_steps} steps, RK4 dt "
          f"{sc.dt * 1e3:g} ms), paper scenario, best of {args.repeat}")

    rows = {}
    for name in NAMES:
        ctrl = sc.controller(name)
        row = {}
        for mode, stride in (("none", n_steps), ("all", 1)):
            def full(ctrl=ctrl, stride=stride):
                r = simulate(sc.plant, ctrl, ref, T_FINAL, sc.dt, disturbance=sc.disturbance,
                             log_every=stride)
                assert r.success, r.message

            def one(ctrl=ctrl):
                simulate(sc.plant, ctrl, ref, ts, sc.dt, disturbance=sc.disturbance)

            full()
            one()  # warm
            t_full = best(full, args.repeat)
            t_one = best(one, args.repeat)
            row[f"run_ms_log_{mode}"] = t_full * 1e3
            row[f"ns_per_step_log_{mode}"] = (t_full - t_one) / (n_steps - 1) * 1e9
            row["call_overhead_us"] = t_one * 1e6
        rows[name] = row
    for name in NAMES:
        for mode in ("none", "all"):
            rows[name][f"controller_ns_per_step_log_{mode}"] = (
                rows[name][f"ns_per_step_log_{mode}"] - rows["pd"][f"ns_per_step_log_{mode}"])

    print()
    print(f"{'controller':<10} {'run [ms]':>9} {'ns/step':>9} {'own ns/step':>12}"
          f"   {'ns/step':>9} {'own ns/step':>12}   {'call [us]':>9}")
    print(f"{'':<10} {'(log=none)':>9} {'':>9} {'(vs PD)':>12}   {'(log=all)':>9} "
          f"{'(vs PD)':>12}")
    for name in NAMES:
        r = rows[name]
        print(f"{name.upper():<10} {r['run_ms_log_none']:9.2f} {r['ns_per_step_log_none']:9.0f} "
              f"{r['controller_ns_per_step_log_none']:12.0f}   {r['ns_per_step_log_all']:9.0f} "
              f"{r['controller_ns_per_step_log_all']:12.0f}   {r['call_overhead_us']:9.0f}")

    doc = {
        "date": datetime.date.today().isoformat(),
        "machine": mach,
        "scenario": "paper", "t_final": T_FINAL, "sample_time": ts, "dt": sc.dt,
        "steps": n_steps, "repeat": args.repeat, "baseline": "pd",
        "definition": "ns_per_step = (best time of a 10 s run - best time of a 1-sample run) / "
                      "(steps - 1); controller_ns_per_step = ns_per_step - PD's ns_per_step; "
                      "log_none: only the first and last samples logged, log_all: every sample",
        "controllers": rows,
    }
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
