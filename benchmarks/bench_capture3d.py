"""Speed of one 3-D capture (issue 19, section 7: a 60 s capture in <= 2 s warm).

The packaged ``capture-3d`` scenario run for 60 s: the pose sensor at its
10 Hz and the MEKF over [0, t_c], the approach re-planned at 1 Hz, the grasp
through contact, the hold, the lock and 47.5 s of detumbling.  By default
every phase's step is 1 ms (control at 1 kHz: ``[scenario] approach_step``
and ``[detumble] step`` set to ``dt`` = 1e-3; ``--packaged-steps`` keeps the
scenario's 4 ms approach and locked phase).  Each run is timed warm (numba
caches compiled; the first run, which may compile, is reported apart) and
the best of ``--repeats`` is taken, with each phase's share
(``Capture3DRun.runtime``).  Measured in the same run: the ratio to the
budget, the real-time factor (simulated over wall seconds), and the ratio
to a baseline, the bare compiled RK4 of the same servicer over the same
60 s at the same 1 ms step with nothing else (no sensing, planning or
contact; its state and momentum logged at every step, as the capture logs
them: ``grasp_kernel.damped_run`` with zero damping), the floor any capture
at that step pays.

``--campaign N``: instead, the first N samples of the packaged campaign
``capture-3d-dispersions`` (its five controllers through
``mission.compare3d.fly_controllers``, as ``spacearm campaign`` flies them),
CPU time per sample, extrapolated to the campaign's 300 samples against
section 7's 5 min; the baseline in the same run, interleaved sample by
sample: the impedance flown from scratch (its own estimation, plan and
approach flight, as before the shared approach), whose rows are the same.

Run: ``python benchmarks/bench_capture3d.py [--repeats 5] [--packaged-steps]``
on a quiet machine (nothing else running: the figures on a loaded machine
say nothing), and record them in ``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from spacearm.mission.capture3d import fly_capture_3d, load_capture_3d
from spacearm.mission.grasp_kernel import damped

BUDGET_S = 2.0        # issue 19, section 7
DURATION_S = 60.0
CAMPAIGN_BUDGET_S = 300.0   # the 300 samples of capture-3d-dispersions


def scenario(packaged_steps: bool):
    sc = load_capture_3d("capture-3d")
    if not packaged_steps:
        dt = sc.settings["dt"]
        sc.settings["approach_step"] = dt
        sc.detumble["step"] = dt
    return sc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--packaged-steps", action="store_true",
                    help="keep the scenario's 4 ms approach and locked steps")
    ap.add_argument("--campaign", type=int, default=0, metavar="N",
                    help="time N samples of capture-3d-dispersions instead")
    args = ap.parse_args()
    if args.campaign:
        campaign(args.campaign)
        return
    sc = scenario(args.packaged_steps)
    hold = DURATION_S - sc.t_capture
    t = time.perf_counter()
    run = fly_capture_3d(sc, hold=hold)
    first = time.perf_counter() - t
    m = run.metrics()
    print(f"capture-3d for {DURATION_S:g} s (t_c = {sc.t_capture:g} s, hold {hold:g} s), "
          f"steps: approach {sc.settings['approach_step'] * 1e3:g} ms, contact "
          f"{sc.settings['dt'] * 1e3:g} ms, locked {sc.detumble['step'] * 1e3:g} ms; "
          f"{m['reason']}, closure at {m['t_closure_s']:.3f} s")
    print(f"first run (may compile): {first:.2f} s")
    best, phases = float("inf"), {}
    for _ in range(args.repeats):
        t = time.perf_counter()
        run = fly_capture_3d(sc, hold=hold)
        wall = time.perf_counter() - t
        if wall < best:
            best, phases = wall, dict(run.runtime)
    print(f"warm, best of {args.repeats}: {best:.3f} s  ({best / BUDGET_S:.2f} of the "
          f"{BUDGET_S:g} s budget; {DURATION_S / best:.0f} x real time)")
    for name, sec in phases.items():
        print(f"  {name:<11} {sec:7.3f} s  ({100 * sec / best:4.1f} %)")
    robot, h = sc.robot, sc.settings["dt"]
    q, v = run.q[0], np.zeros(robot.nv)
    n = int(round(DURATION_S / h))
    damped(robot, q, v, np.zeros((robot.n_joints, robot.n_joints)), h, 10)    # compiled
    bare = float("inf")
    for _ in range(args.repeats):
        t = time.perf_counter()
        damped(robot, q, v, np.zeros((robot.n_joints, robot.n_joints)), h, n)
        bare = min(bare, time.perf_counter() - t)
    print(f"baseline, the bare RK4 of {robot.name} for {DURATION_S:g} s at {h * 1e3:g} ms: "
          f"{bare:.3f} s; the capture costs {best / bare:.1f} x that")
    print("(figures from a loaded machine say nothing: measure on a quiet one)")


def campaign(n: int) -> None:
    from spacearm.campaign import sampling
    from spacearm.campaign.spec import load_campaign
    from spacearm.mission.compare3d import fly_controllers
    from spacearm.mission.planning import PlanningError

    camp = load_campaign("capture-3d-dispersions")
    names = list(camp.controllers)
    joint = [name for name in names if name != "impedance"]

    def shared(sc):
        fly_controllers(sc, names)

    def apart(sc):   # the baseline: the impedance from scratch
        fly_controllers(sc, joint)
        fly_capture_3d(sc, controller="impedance")

    shared(sampling.build(camp, 0, sampling.values(camp, 0)))   # compile, warm
    cost = {"shared": 0.0, "apart": 0.0}
    for i in range(n):
        for name, fly in (("shared", shared), ("apart", apart)):
            sc = sampling.build(camp, i, sampling.values(camp, i))
            t = time.process_time()
            try:
                fly(sc)
            except PlanningError:
                pass
            cost[name] += time.process_time() - t
    per = {k: v / n for k, v in cost.items()}
    total = camp.samples * per["shared"]
    print(f"capture-3d-dispersions, {n} samples x {len(names)} controllers, CPU s per sample: "
          f"shared approach {per['shared']:.3f}, impedance apart (baseline) "
          f"{per['apart']:.3f}: {per['apart'] / per['shared']:.2f} x")
    print(f"extrapolated to {camp.samples} samples on one core: {total:.0f} s "
          f"({total / CAMPAIGN_BUDGET_S:.2f} of the {CAMPAIGN_BUDGET_S:g} s budget)")


if __name__ == "__main__":
    main()
