"""How long does a cold numba cache take to compile one closed-loop kernel?

For each kernel (a packaged scenario and a controller), a fresh Python
process with an empty ``NUMBA_CACHE_DIR`` makes one 0.01 s run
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

Run: ``python benchmarks/bench_compile.py`` (about 2 minutes on an idle core);
``--kernels ctc nsmctc`` for some of them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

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
    ap.add_argument("--kernels", nargs="+", choices=list(KERNELS), default=list(KERNELS))
    ap.add_argument("--passes", action="store_true", help="list the kernel's slowest passes")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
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
