"""How fast is ``spacearm.simulate``, against the SciPy loop a user would write?

1. Single run: a 10 s computed-torque (CTC) run of the paper's sine at
   1 kHz (sample time = RK4 step = 1 ms), the paper's sine disturbance, and a
   plant that differs from the controller's model (link-2 mass +20 %, start
   off the reference) so that the trajectory is not trivially the reference.

   * spacearm: ``simulate`` (compiled kernel), warm (called once first),
     best of ``--repeat`` runs.
   * SciPy baseline, written the textbook way: M, C, G of the two-link arm in
     numpy, a Python right-hand side, the CTC law evaluated in Python at each
     control sample and held over the period (zero-order hold) by calling
     ``solve_ivp(method="RK45")`` once per 1 ms period, default tolerances,
     restarting from the previous end state.  That is the natural way to
     simulate a sampled controller with solve_ivp (a single solve_ivp call
     with a piecewise torque would let the adaptive step straddle the
     sample instants and hide the controller inside the right-hand side).
     Best of ``--repeat-scipy`` runs.

   Both are checked to give the same trajectory (max |q difference|, printed).

2. Batch: 1000 parameter samples (random link-2 masses) through
   ``simulate_batch`` in one call (numba prange over the cores) against 1000
   sequential ``simulate`` calls; runs per second of each.  Both log every
   100th sample (1000 runs x 10 001 samples at full logging would be ~1.8 GB).

3. Memory against the run length (``--memory 10,100,300``, instead of 1 and 2):
   ``spacearm simulate --scenario paper --controller ctc --t-final T`` (the
   paper's task at 0.1 ms, every sample logged: 100 001 samples for 10 s,
   1 000 001 for 100 s, 3 000 001 for 300 s) in a child process for each T;
   its peak resident memory from ``os.wait4``, its wall time and the size of
   ``timeseries.csv``.  Flat in T means the run is written window by window
   and its metrics computed as it passes, not held.

Run: ``python benchmarks/bench_simulate.py`` (about a minute on 2 cores);
``python benchmarks/bench_simulate.py --memory 10,100,300`` (about a minute).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from spacearm import CTC, ArmParams, FixedBaseArm, Sine, SineDisturbance, simulate, simulate_batch

T_FINAL = 10.0
TS = 1e-3                      # control period = RK4 step [s]
KP = (12.5, 12.5)              # paper, section 4
KD = (12.5, 12.5)
NOMINAL = ArmParams()          # controller's model: 1 kg, 1 m, point masses, g = 9.8
TRUE = ArmParams(m=(1.0, 1.2))  # the plant: link 2 heavier than modelled
DIST = SineDisturbance()       # paper: T_d = (0.002, 0.2) sin(t) N m
Q0_OFFSET = np.array([0.05, -0.05])  # initial error [rad]


# -- the SciPy baseline, written from the textbook ------------------------------------

def arm_terms(p: ArmParams, q, qd):
    """M(q), C(q, qd), G(q) of the planar two-link arm (Spong; angles from the x axis,
    gravity along -y)."""
    m1, m2 = p.m
    l1, _ = p.l
    c1, c2 = p.lc
    i1, i2 = p.I
    cos2 = math.cos(q[1])
    m12 = m2 * (c2 * c2 + l1 * c2 * cos2) + i2
    M = np.array([[m1 * c1 * c1 + i1 + m2 * (l1 * l1 + c2 * c2 + 2 * l1 * c2 * cos2) + i2, m12],
                  [m12, m2 * c2 * c2 + i2]])
    h = -m2 * l1 * c2 * math.sin(q[1])
    C = np.array([[h * qd[1], h * (qd[0] + qd[1])],
                  [-h * qd[0], 0.0]])
    g12 = m2 * c2 * p.g * math.cos(q[0] + q[1])
    G = np.array([(m1 * c1 + m2 * l1) * p.g * math.cos(q[0]) + g12, g12])
    return M, C, G


def reference(t):
    """The paper's sine: q_d = a + a sin(2 pi t / 10 - pi/2), a = (27.5, 42.5) deg."""
    a = np.radians([27.5, 42.5])
    w = 2 * math.pi / 10.0
    arg = w * t - math.pi / 2
    return a + a * math.sin(arg), a * w * math.cos(arg), -a * w * w * math.sin(arg)


def plant_rhs(t, x, tau):
    q, qd = x[:2], x[2:]
    M, C, G = arm_terms(TRUE, q, qd)
    td = np.array(DIST.amplitude) * np.sin(np.array(DIST.omega) * t + np.array(DIST.phase))
    qdd = np.linalg.solve(M, tau - C @ qd - G - td)
    return np.concatenate([qd, qdd])


def ctc_law(t, x):
    q, qd = x[:2], x[2:]
    qr, qdr, qddr = reference(t)
    e, ed = q - qr, qd - qdr
    M, C, G = arm_terms(NOMINAL, q, qd)
    return M @ (qddr - np.array(KD) * ed - np.array(KP) * e) + C @ qd + G


def scipy_run(x0):
    n = int(round(T_FINAL / TS))
    x = np.array(x0, dtype=float)
    qs = np.empty((n + 1, 2))
    qs[0] = x[:2]
    for k in range(n):
        t = k * TS
        tau = ctc_law(t, x)                       # sampled, held over [t, t + Ts)
        sol = solve_ivp(plant_rhs, (t, t + TS), x, method="RK45", args=(tau,))
        x = sol.y[:, -1]
        qs[k + 1] = x[:2]
    return qs


# -- spacearm ------------------------------------------------------------------------

def spacearm_setup():
    ref = Sine.paper()
    qr, qdr, _ = ref.evaluate([0.0])
    x0 = np.concatenate([qr[0] + Q0_OFFSET, qdr[0]])
    ctrl = CTC(model=FixedBaseArm(NOMINAL), sample_time=TS, kp=KP, kd=KD)
    return FixedBaseArm(TRUE), ctrl, ref, x0


def best_of(fn, n):
    times = []
    out = None
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def machine() -> str:
    return (f"{platform.platform()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} CPUs, Python {platform.python_version()}, "
            f"numpy {np.__version__}")


def simulate_rss(t_final: float, workdir: Path) -> dict:
    """Peak RSS [MiB] of ``spacearm simulate`` for a run of ``t_final`` seconds."""
    out = workdir / f"out-{t_final:g}"
    cmd = [sys.executable, "-m", "spacearm", "simulate", "--scenario", "paper",
           "--controller", "ctc", "--t-final", f"{t_final:g}", "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"simulate --t-final {t_final:g} failed: {err}")
    return {"t_final": t_final, "peak_rss_mib": usage.ru_maxrss / 1024, "seconds": seconds,
            "csv_mib": (out / "timeseries.csv").stat().st_size / 1024 ** 2}


def memory(lengths: list[float], json_path: str | None) -> int:
    print(f"machine: {machine()}")
    print("memory: spacearm simulate --scenario paper --controller ctc (0.1 ms, every sample "
          "logged)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        simulate_rss(0.01, Path(tmp))   # warm numba's cache (not counted)
        for t in lengths:
            r = simulate_rss(t, Path(tmp))
            rows.append(r)
            print(f"  --t-final {t:6g} s: peak RSS {r['peak_rss_mib']:7.1f} MiB, "
                  f"{r['seconds']:6.1f} s, timeseries.csv {r['csv_mib']:7.1f} MiB", flush=True)
    if len(rows) > 1:
        print(f"  peak RSS of the longest / the shortest: "
              f"{rows[-1]['peak_rss_mib'] / rows[0]['peak_rss_mib']:.2f} "
              f"(run length x{rows[-1]['t_final'] / rows[0]['t_final']:g})")
    if json_path:
        Path(json_path).write_text(json.dumps({"machine": machine(), "memory": rows},
                                              indent=2) + "\n")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20, help="spacearm repeats (best of)")
    ap.add_argument("--repeat-scipy", type=int, default=3, help="SciPy repeats (best of)")
    ap.add_argument("--batch", type=int, default=1000, help="parameter samples")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    ap.add_argument("--memory", default=None, metavar="SECONDS,...",
                    help="instead: peak RSS of spacearm simulate for these run lengths")
    args = ap.parse_args(argv)
    if args.memory:
        return memory([float(x) for x in args.memory.split(",")], args.json)

    print(f"machine: {machine()}")
    print(f"single run: CTC, paper sine, {T_FINAL:g} s at {1 / TS:g} Hz "
          f"({int(T_FINAL / TS)} control samples, RK4 step {TS * 1e3:g} ms)")
    plant, ctrl, ref, x0 = spacearm_setup()

    def sa():
        return simulate(plant, ctrl, ref, T_FINAL, TS, x0=x0, disturbance=DIST)

    t_compile = time.perf_counter()
    res = sa()                                       # warm: compile / load the cache
    t_compile = time.perf_counter() - t_compile
    assert res.success, res.message
    t_sa, res = best_of(sa, args.repeat)
    t_sp, q_sp = best_of(lambda: scipy_run(x0), args.repeat_scipy)
    diff = float(np.max(np.abs(res.q - q_sp)))
    err = float(np.max(np.abs(res.e)))
    print(f"  spacearm.simulate     {t_sa * 1e3:9.2f} ms  (best of {args.repeat}; first call "
          f"{t_compile:.2f} s incl. compile/cache load)")
    print(f"  SciPy solve_ivp loop  {t_sp * 1e3:9.2f} ms  (best of {args.repeat_scipy}; RK45, "
          "one call per sample period)")
    print(f"  ratio                 {t_sp / t_sa:9.0f} x")
    print(f"  same trajectory: max |q_spacearm - q_scipy| = {diff:.2e} rad "
          f"(max tracking error {err:.2e} rad)")
    if diff > 1e-5:
        print("  WARNING: the two trajectories differ; the comparison is not fair")

    # -- batch
    n = args.batch
    rng = np.random.default_rng(12345)
    m2 = rng.uniform(0.5, 2.0, n)
    plants = [FixedBaseArm(ArmParams(m=(1.0, float(m)))) for m in m2]
    kw = dict(x0=x0, disturbance=DIST, log_every=100)
    simulate_batch(plants[:4], ctrl, ref, T_FINAL, TS, **kw)  # warm the parallel kernel
    t_batch, batch = best_of(lambda: simulate_batch(plants, ctrl, ref, T_FINAL, TS, **kw), 3)

    def sequential():
        return [simulate(p, ctrl, ref, T_FINAL, TS, **kw) for p in plants]

    t_seq, seq = best_of(sequential, 2)
    same = max(float(np.max(np.abs(a.q - b.q))) for a, b in zip(batch, seq, strict=True))
    print(f"batch: {n} runs (random link-2 mass 0.5-2 kg), same 10 s CTC run, log every 100th")
    print(f"  simulate_batch, one call  {t_batch:7.2f} s  {n / t_batch:8.0f} runs/s  (best of 3)")
    print(f"  {n} x simulate            {t_seq:7.2f} s  {n / t_seq:8.0f} runs/s  (best of 2)")
    print(f"  speed-up                  {t_seq / t_batch:7.2f} x  "
          f"(max |q| difference batch vs sequential: {same:.1e} rad)")

    if args.json:
        with open(args.json, "w") as fh:
            json.dump({
                "machine": machine(), "t_final": T_FINAL, "sample_time": TS,
                "spacearm_ms": t_sa * 1e3, "scipy_ms": t_sp * 1e3, "ratio": t_sp / t_sa,
                "max_q_diff_rad": diff, "batch_runs": n,
                "batch_runs_per_s": n / t_batch, "sequential_runs_per_s": n / t_seq,
            }, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
