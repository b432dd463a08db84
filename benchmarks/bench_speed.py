"""The speed targets of issue 22, as ratios measured in one run.

1. **Per control step** (the controller's compiled step over a real run's
   states, as the simulator calls it, CPU time, the controllers interleaved:
   :func:`spacearm.experiments.cost.cost_per_step`) of PD, CTC, SMC and
   NSMCTC on the paper's arm (``paper-1khz``), and a 10 s ``simulate`` run at
   1 kHz of CTC and NSMCTC.
2. **simulate_batch**: closed-loop steps per second per core of the four
   laws on the paper's arm (``--runs`` runs of 10 s at 1 kHz), on one thread
   and on every core (the scaling), and on every core beside one busy
   process (a shared machine: the share of the quiet rate it keeps).
3. **The servicer's CTC closed loop** (``servicer_7dof`` free base, the
   controller holding H* and C* at zero momentum) in ``simulate_batch``: RK4
   steps per second per core.

Run: ``python benchmarks/bench_speed.py`` (about 2 minutes); record the
figures in ``benchmarks/README.md`` (measured on a quiet machine).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import time

import numpy as np

import spacearm as sa
from spacearm.experiments.cost import cost_per_step
from spacearm.scenarios import load_scenario

LAWS = ("pd", "ctc", "smc", "nsmctc")


@contextlib.contextmanager
def busy_process():
    """One other process spinning on a core while the block runs."""
    p = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    time.sleep(0.5)
    try:
        yield
    finally:
        p.kill()
        p.wait()


def best(fn, repeat: int) -> float:
    fn()
    b = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        b = min(b, time.perf_counter() - t)
    return b


def batch_rates(sc, runs: int, t_final: float, repeat: int) -> dict:
    """Closed-loop steps/s per core of each law: one thread, every core,
    every core beside a busy process."""
    ref = sc.reference()
    plants = [sc.plant] * runs
    steps = runs * int(round(t_final / sc.sample_time))
    cores = os.cpu_count() or 1
    out = {}
    for law in LAWS:
        ctrl = sc.controller(law)

        def go(parallel, ctrl=ctrl):
            rs = sa.simulate_batch(plants, ctrl, ref, t_final, sc.dt, parallel=parallel,
                                   disturbance=sc.disturbance, log_every=10**9)
            assert all(r.success for r in rs)

        one = best(lambda: go(False), repeat)
        every = best(lambda: go(True), repeat)
        with busy_process():
            shared = best(lambda: go(True), repeat)
        out[law] = {"one_thread": steps / one, "every_core": steps / every / cores,
                    "scaling": one / every, "busy_share": every / shared}
    return out


def servicer_batch(runs: int, repeat: int) -> dict:
    robot = sa.Robot.packaged("servicer_7dof", base="free")
    ctrl = sa.CTC(model=robot, kp=25.0, kd=10.0)
    ref = sa.Sine(offset=0.17, amplitude=0.3, period=10.0, phase=0.0)
    t_final, dt = 2.0, 1e-3
    steps = runs * int(round(t_final / dt))
    cores = os.cpu_count() or 1
    t = best(lambda: sa.simulate_batch([robot] * runs, ctrl, ref, t_final, dt, parallel=True,
                                       log_every=10**9), repeat)
    return {"rk4_steps_per_s_per_core": steps / t / cores}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=400, help="runs per batch (paper's arm)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    sc = load_scenario("paper-1khz")
    cost_per_step(sc, t_final=0.1, repeats=1)   # compile
    step = cost_per_step(sc, t_final=2.0, repeats=7)["ns_per_step"]
    print("per control step, paper's arm at 1 kHz (CPU time, interleaved):")
    for law in LAWS:
        print(f"  {law.upper():<7} {step[law]:7.1f} ns")
    print(f"  NSMCTC / CTC: {step['nsmctc'] / step['ctc']:.2f} (target <= 1.5); "
          f"CTC {step['ctc']:.1f} ns (target <= 25)")
    ref = sc.reference()
    runs = {}
    for law in ("ctc", "nsmctc"):
        ctrl = sc.controller(law)
        runs[law] = best(lambda ctrl=ctrl: sa.simulate(sc.plant, ctrl, ref, 10.0, sc.dt,
                                                       disturbance=sc.disturbance), 10)
        print(f"  simulate, 10 s at 1 kHz, {law.upper()}: {runs[law] * 1e3:.2f} ms "
              f"(target <= 3 ms)")
    rates = batch_rates(sc, args.runs, 10.0, args.repeat)
    print(f"simulate_batch, {args.runs} runs of 10 s at 1 kHz, closed-loop steps/s per core:")
    print(f"  {'law':<7}{'one thread':>12}{'every core':>12}{'scaling':>9}{'busy share':>12}")
    for law, r in rates.items():
        print(f"  {law.upper():<7}{r['one_thread'] / 1e6:>10.2f} M{r['every_core'] / 1e6:>10.2f} M"
              f"{r['scaling']:>8.2f}x{r['busy_share']:>11.0%}")
    serv = servicer_batch(max(4, 2 * (os.cpu_count() or 1)), args.repeat)
    print(f"servicer CTC closed loop in simulate_batch: "
          f"{serv['rk4_steps_per_s_per_core'] / 1e3:.0f} k RK4 steps/s per core (target >= 250 k)")
    print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"ns_per_step": step, "simulate_10s_s": runs, "batch": rates,
                       "servicer": serv}, f, indent=2)


if __name__ == "__main__":
    main()
