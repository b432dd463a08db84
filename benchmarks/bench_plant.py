"""The paper arm's closed form without libm against its glibc backend (issue 22).

Each figure is a ratio measured in one process, the two backends interleaved
round by round (CPU time, best of ``--rounds``):

1. **The plant alone**: the RK4 step of the fixed-base closed form
   (``closed_form.fixed_step`` against ``fixed_step_glibc``) over 10^5 steps of
   an open loop (a stiff P torque), no controller, no log.
2. **The controller's step** (``experiments.cost``'s loop over the states of a
   1 s paper run) of PD, CTC, SMC and NSMCTC on the default model and on the
   glibc one.
3. **simulate**, 10 s at 1 kHz (``paper-1khz``), CTC and NSMCTC, plant and model
   on each backend.
4. **simulate_batch** on one thread, ``--runs`` runs of 10 s, the four laws.

Run: ``python benchmarks/bench_plant.py`` (a few minutes the first time: the
glibc backend's kernels compile); record the figures in ``benchmarks/README.md``
from a quiet machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
from numba import njit

import spacearm as sa
from spacearm.experiments import cost
from spacearm.models.backends import closed_form as cf
from spacearm.scenarios import load_scenario

LAWS = ("pd", "ctc", "smc", "nsmctc")


@njit(error_model="numpy")
def _plant_fast(p, x, dist, n, dt):
    plant = cf.ClosedFixedPlant(cf.NO_TOPOLOGY, p, p)
    tau = np.zeros(2)
    for k in range(n):
        tau[0] = -40.0 * (x[0] - 0.5) - 10.0 * x[2]
        tau[1] = -40.0 * (x[1] - 1.0) - 10.0 * x[3]
        cf.fixed_step(plant, x, k * dt, dt, tau, dist)


@njit(error_model="numpy")
def _plant_glibc(p, x, dist, n, dt):
    plant = cf.ClosedFixedPlantGlibc(cf.NO_TOPOLOGY, p, p)
    tau = np.zeros(2)
    for k in range(n):
        tau[0] = -40.0 * (x[0] - 0.5) - 10.0 * x[2]
        tau[1] = -40.0 * (x[1] - 1.0) - 10.0 * x[3]
        cf.fixed_step_glibc(plant, x, k * dt, dt, tau, dist)


def cpu_best(fns: dict, rounds: int) -> dict:
    """Best CPU time of each callable, all of them timed in turn in each round."""
    for f in fns.values():
        f()
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(rounds):
        for k, f in fns.items():
            t = time.process_time()
            f()
            best[k] = min(best[k], time.process_time() - t)
    return best


def on_glibc(sc, law):
    """The law's controller and the plant, both on the glibc backend."""
    c = sc.controller(law)
    return sc.plant.using(cf.GLIBC), dataclasses.replace(c, model=c.model.using(cf.GLIBC))


def step_loops(sc, law):
    out = {}
    for var in ("fast", "glibc"):
        ctrl = sc.controller(law)
        if var == "glibc":
            ctrl = on_glibc(sc, law)[1]
        p = cost.step_loop(sc, ctrl, 1.0)

        def go(p=p):
            p.run(p.arrays(), np.zeros(2), 10)
        out[var] = (go, 10 * p.Y.shape[0])
    return out


def table(title, best, per, unit, scale):
    print(title)
    for k in sorted({k.rsplit("/", 1)[0] for k in best}):
        f, g = best[k + "/fast"] / per[k], best[k + "/glibc"] / per[k]
        print(f"  {k:<8} no libm {f * scale:9.2f} {unit}   glibc {g * scale:9.2f} {unit}"
              f"   ratio {f / g:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--runs", type=int, default=200, help="runs per batch")
    ap.add_argument("--no-batch", action="store_true")
    args = ap.parse_args()
    sc = load_scenario("paper-1khz")
    p = sc.plant.two_link.vector
    dist = sc.disturbance.vector(2)
    n = 100_000
    x0 = np.array([0.2, 0.3, 0.0, 0.0])
    best = cpu_best({"RK4/fast": lambda: _plant_fast(p, x0.copy(), dist, n, 1e-3),
                     "RK4/glibc": lambda: _plant_glibc(p, x0.copy(), dist, n, 1e-3)}, args.rounds)
    table("the plant alone (RK4 step of the closed form, open loop):", best, {"RK4": n},
          "ns/step", 1e9)

    fns, per = {}, {}
    for law in LAWS:
        for var, (go, steps) in step_loops(sc, law).items():
            fns[f"{law}/{var}"] = go
            per[law] = steps
    table("the controller's step (cost loop over a 1 s run's states):",
          cpu_best(fns, args.rounds), per, "ns/step", 1e9)

    ref = sc.reference()
    fns = {}
    for law in ("ctc", "nsmctc"):
        plant_g, ctrl_g = on_glibc(sc, law)
        ctrl = sc.controller(law)
        fns[f"{law}/fast"] = lambda c=ctrl: sa.simulate(sc.plant, c, ref, 10.0, sc.dt,
                                                       disturbance=sc.disturbance)
        fns[f"{law}/glibc"] = lambda c=ctrl_g, pg=plant_g: sa.simulate(
            pg, c, ref, 10.0, sc.dt, disturbance=sc.disturbance)
    table("simulate, 10 s at 1 kHz (target <= 3 ms):", cpu_best(fns, args.rounds),
          {"ctc": 1, "nsmctc": 1}, "ms", 1e3)

    if not args.no_batch:
        fns, per = {}, {}
        steps = args.runs * 10_000
        for law in LAWS:
            plant_g, ctrl_g = on_glibc(sc, law)
            ctrl = sc.controller(law)
            for var, (pl, c) in (("fast", (sc.plant, ctrl)), ("glibc", (plant_g, ctrl_g))):
                fns[f"{law}/{var}"] = lambda pl=pl, c=c: sa.simulate_batch(
                    [pl] * args.runs, c, ref, 10.0, sc.dt, parallel=False,
                    disturbance=sc.disturbance, log_every=10**9)
            per[law] = steps
        best = cpu_best(fns, max(3, args.rounds // 3))
        print(f"simulate_batch, {args.runs} runs of 10 s, one thread (target >= 5 M steps/s):")
        for law in LAWS:
            f, g = per[law] / best[f"{law}/fast"], per[law] / best[f"{law}/glibc"]
            print(f"  {law:<8} no libm {f / 1e6:6.2f} M/s   glibc {g / 1e6:6.2f} M/s"
                  f"   ratio {f / g:.3f}")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores: the ratios are "
          f"the figures; absolute times need a quiet machine")


if __name__ == "__main__":
    main()
