"""What does a cold numba cache cost: the first run a new user makes, and one kernel?

**Targets** (the default; issue 24 section 6): the two first runs the issue
budgets, each in a fresh Python process with an empty ``NUMBA_CACHE_DIR``:

* ``servicer-simulate``: ``spacearm simulate --robot servicer_7dof --base
  free`` (10 s, CTC, every output file), budget 15 s;
* ``api-snippet``: the first Python block of the README, or of
  ``docs/api.md`` where the README has none (the paper's arm under CTC, SMC
  and NSMCTC through ``scenarios.run`` and ``evaluate``, then
  ``sa.simulate`` of a FixedBaseArm), budget 10 s.

The figures are the CPU time (user + system) of the child process, from
``os.wait4`` (with the forked copies it compiles in and reaps:
``SPACEARM_COMPILE_JOBS``, ``kernel.compiled_kernel``): the time the machine
spent, which other jobs inflate much less than the wall time; and the wall
time, what the user waits, which the forked compile makes shorter than the
CPU time on a machine with a free core (on a loaded one it cannot: compare
``--jobs 1`` and ``--jobs 2`` in one sitting).  The load average is printed
beside them.  A second run
on the now warm cache is printed too (what every later run costs).  With
``--baseline OTHER/src`` (the ``src`` folder of another checkout, e.g. ``git
worktree add --detach /tmp/base <commit>``) both versions are measured,
baseline then current, ``--rounds`` times, and the best of each is compared;
the snippet's text is this checkout's for both.

**Kernels** (``--kernels NAME ...``): for each kernel (a packaged scenario
and a controller), a fresh Python process with an empty ``NUMBA_CACHE_DIR`` makes one 0.01 s run
(``spacearm.scenarios.run``), which compiles the kernel of that (plant,
controller, model) combination; a second 0.01 s run (warm, in memory) is
subtracted, so the figure is the compile time.  numba's compile events
(``numba.core.event``, kind ``numba:compile``) split it into the kernel's own
passes (typing, inlining and lowering of its inlined body) and the functions
it calls that numba compiles separately (the non-inlined pieces, numba's own
helpers); with ``--passes`` the kernel's slowest compiler passes are listed.

The kernels are compiled one after the other (each in its own process), so
the figures do not include the contention of two compiles at once; on a
shared machine the load average is printed beside them, and the CPU time of
the compiling process (``time.process_time``), which other jobs inflate much
less than the wall time.

Run: ``python benchmarks/bench_compile.py [--baseline /tmp/base/src] [--rounds 2]``
(the targets: about a minute per version and round on an idle core);
``python benchmarks/bench_compile.py --kernels paper-ctc servicer-ctc`` for
kernels (``--kernels all``: every one, about 2 minutes).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
BUDGET_S = {"servicer-simulate": 15.0, "api-snippet": 10.0}
JOBS = None   # SPACEARM_COMPILE_JOBS of the children (--jobs), else theirs

KERNELS = {  # name -> (scenario, controller)
    "paper-ctc": ("paper", "ctc"),
    "paper-smc": ("paper", "smc"),
    "paper-nsmctc": ("paper", "nsmctc"),
    "free-floating-nsmctc": ("free-floating", "nsmctc"),
    "servicer-ctc": ("servicer", "ctc"),
}

CHILD = r"""
import gc, json, sys, time
from numba.core import event as ev
from spacearm.scenarios import load_scenario, run

scenario, controller, passes = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
stack, nested = [], []

class Compiles(ev.Listener):
    def on_start(self, e):
        stack.append([e.data["dispatcher"].py_func.__qualname__, time.perf_counter()])
    def on_end(self, e):
        name, t0 = stack.pop()
        if len(stack) == 1:  # called by the kernel and compiled on its own
            nested.append((name, time.perf_counter() - t0))

sc = load_scenario(scenario)
t0, c0 = time.perf_counter(), time.process_time()
with ev.install_listener("numba:compile", Compiles()):
    run(sc, controller, t_final=0.01)
cold = time.perf_counter() - t0
cold_cpu = time.process_time() - c0
t0, c0 = time.perf_counter(), time.process_time()
run(sc, controller, t_final=0.01)
warm = time.perf_counter() - t0
warm_cpu = time.process_time() - c0
out = {"compile_s": cold - warm, "compile_cpu_s": cold_cpu - warm_cpu,
       "nested_s": sum(t for _, t in nested), "nested": sorted(nested, key=lambda kv: -kv[1])[:8]}
if passes:
    for obj in gc.get_objects():
        if type(obj).__name__ == "CPUDispatcher" and ".kernel_batch_" in obj.py_func.__qualname__:
            md = obj.get_metadata(obj.signatures[0])["pipeline_times"]["nopython"]
            tot = {k: v.init + v.run + v.finalize for k, v in md.items()}
            out["passes"] = sorted(tot.items(), key=lambda kv: -kv[1])[:6]
print(json.dumps(out))
"""


def snippet() -> str:
    """The first Python block of the README, else of docs/api.md (where the
    README's API example moved when the README shrank)."""
    for doc in (HERE.parent / "README.md", HERE.parent / "docs" / "api.md"):
        m = re.search(r"```python\n(.*?)```", doc.read_text(), re.S)
        if m:
            return m.group(1)
    raise SystemExit("no ```python block in README.md or docs/api.md")


def target_argv(name: str, out: str) -> list[str]:
    if name == "servicer-simulate":
        return [sys.executable, "-m", "spacearm", "simulate", "--robot", "servicer_7dof",
                "--base", "free", "--out", out]
    return [sys.executable, "-c", snippet()]


def run_child(argv: list[str], env: dict) -> tuple[float, float]:
    """(CPU = user + system, wall) seconds of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv[:6])}: exit {proc.returncode}: "
                         f"{err.strip().splitlines()[-1:]}")
    return usage.ru_utime + usage.ru_stime, wall


def measure_target(name: str, src: Path) -> dict:
    """One cold and one warm run of target ``name`` with the package of ``src``."""
    with tempfile.TemporaryDirectory(prefix="spacearm-bench-compile-") as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(tmp, "numba"),
               "PYTHONPATH": str(src), "MPLBACKEND": "Agg"}
        if JOBS is not None:
            env["SPACEARM_COMPILE_JOBS"] = str(JOBS)
        before = load()
        cold_cpu, cold_wall = run_child(target_argv(name, os.path.join(tmp, "out1")), env)
        warm_cpu, warm_wall = run_child(target_argv(name, os.path.join(tmp, "out2")), env)
    return {"cold_cpu_s": cold_cpu, "cold_wall_s": cold_wall, "warm_cpu_s": warm_cpu,
            "warm_wall_s": warm_wall, "load_before": before, "load_after": load()}


def targets(args) -> dict:
    versions = {"current": SRC}
    if args.baseline is not None:
        versions = {"baseline": args.baseline.resolve(), "current": SRC}
    rounds = {v: {t: [] for t in args.targets} for v in versions}
    for r in range(args.rounds):
        for t in args.targets:
            for v, src in versions.items():
                m = measure_target(t, src)
                rounds[v][t].append(m)
                print(f"round {r + 1} {v:8s} {t:18s} cold {m['cold_cpu_s']:6.1f} s CPU "
                      f"({m['cold_wall_s']:6.1f} s wall), warm {m['warm_cpu_s']:5.1f} s CPU; "
                      f"load {m['load_before']} -> {m['load_after']}", flush=True)
    rows = {}
    print(f"\n{'target':18s}{'budget':>8s}" + "".join(f"{v + ' cold':>22s}" for v in versions)
          + "   (best CPU / best wall of the rounds, s)")
    for t in args.targets:
        best = {v: min(m["cold_cpu_s"] for m in rounds[v][t]) for v in versions}
        wall = {v: min(m["cold_wall_s"] for m in rounds[v][t]) for v in versions}
        rows[t] = {"budget_s": BUDGET_S[t], **{f"{v}_cold_cpu_s": b for v, b in best.items()},
                   **{f"{v}_cold_wall_s": b for v, b in wall.items()},
                   "rounds": {v: rounds[v][t] for v in versions}}
        line = f"{t:18s}{BUDGET_S[t]:8.1f}" + "".join(f"{best[v]:13.1f} /{wall[v]:6.1f}"
                                                      for v in versions)
        if "baseline" in best:
            line += (f"   current/baseline CPU {best['current'] / best['baseline']:.2f}, "
                     f"wall {wall['current'] / wall['baseline']:.2f}")
        print(line)
    return rows


def load() -> str:
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


def measure(scenario: str, controller: str, passes: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="spacearm-bench-compile-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        res = subprocess.run([sys.executable, "-c", CHILD, scenario, controller,
                              "1" if passes else "0"], env=env, capture_output=True, text=True,
                             check=False)
    if res.returncode != 0:
        raise SystemExit(f"{scenario}/{controller}: {res.stderr.strip().splitlines()[-1:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", nargs="+", choices=list(BUDGET_S), default=list(BUDGET_S),
                    help="the first runs to measure (the default mode)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="the src/ folder of another checkout, measured beside this one")
    ap.add_argument("--rounds", type=int, default=1, help="interleaved rounds (best is kept)")
    ap.add_argument("--kernels", nargs="+", choices=[*KERNELS, "all"], default=None,
                    help="measure these kernels instead of the targets")
    ap.add_argument("--passes", action="store_true", help="list the kernel's slowest passes")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    ap.add_argument("--jobs", type=int, choices=(1, 2), default=None,
                    help="SPACEARM_COMPILE_JOBS of the targets' processes (default: theirs)")
    args = ap.parse_args(argv)
    global JOBS
    JOBS = args.jobs
    if args.kernels is None:
        rows = targets(args)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=2)
        return 0
    if "all" in args.kernels:
        args.kernels = list(KERNELS)
    rows = {}
    for name in args.kernels:
        before = load()
        r = measure(*KERNELS[name], args.passes)
        r["load_before"], r["load_after"] = before, load()
        rows[name] = r
        print(f"{name:22s} compile {r['compile_s']:6.1f} s wall, {r['compile_cpu_s']:6.1f} s CPU  "
              f"(separately compiled callees "
              f"{r['nested_s']:5.1f} s; load {before} -> {r['load_after']})", flush=True)
        for callee, t in r["nested"][:4]:
            print(f"{'':24s}{t:6.2f} s  {callee}")
        for p, t in r.get("passes", []):
            print(f"{'':24s}{t:6.2f} s  pass {p}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
