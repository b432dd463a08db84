"""The cost of the tree algorithms and of a closed-loop run, against another tree.

Issue 18 bundled the parameters of the compiled functions (no compiled
function takes more than 8 arguments).  The tuples are typed natively by
numba and unpacked after inlining, so the machine code should not change.
This script checks it: it times, in separate processes each with a warm
cache, the ABA, RNEA, CRBA and RK4 step of ``servicer_7dof`` on the free base
(inside a compiled loop, so without Python's call overhead) and a 10 s CTC
run of the ``servicer`` and ``paper`` scenarios, for two source trees taken
in turn (A, B, A, B, ...), and prints the best of each and their ratio.

Run::

    python benchmarks/bench_signatures.py --compare /path/to/before/src src

(``--rounds`` rounds, default 3; each tree gets its own ``NUMBA_CACHE_DIR``,
``--caches`` to reuse two).
``python benchmarks/bench_signatures.py`` alone times the ``spacearm`` it
imports and prints one JSON line.  Figures are only meaningful on a quiet
machine.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

N_CALLS = 20000
REPEAT = 5


def measure() -> dict[str, float]:
    """Seconds per call (algorithms) and per run (scenarios) of the imported tree."""
    import warnings

    import numpy as np
    from numba import njit

    from spacearm.models import spatial as sp
    from spacearm.models.robot import Robot
    from spacearm.scenarios import load_scenario, run

    warnings.simplefilter("ignore")
    bundled = len(inspect.signature(sp.rk4_step.py_func).parameters) <= 8

    @njit
    def aba_loop(topo, body, g, q, v, tau, W, out, n):
        for _ in range(n):
            sp.aba(topo, body, g, q, v, tau, W, out)

    @njit
    def rnea_loop(topo, body, g, q, v, a, W, out, n):
        for _ in range(n):
            sp.rnea(topo, body, g, q, v, a, W, out)

    @njit
    def crba_loop(topo, body, q, W, H, n):
        for _ in range(n):
            sp.crba(topo, body, q, W, H)

    if bundled:
        @njit
        def rk4_loop(topo, body, g, q, v, tau, dt, W, scratch, n):
            for _ in range(n):
                sp.rk4_step(topo, body, g, (q, v), (tau, tau, tau), dt, (W, scratch))
    else:
        @njit
        def rk4_loop(topo, body, g, q, v, tau, dt, W, scratch, n):
            for _ in range(n):
                sp.rk4_step(topo, body, g, q, v, tau, tau, tau, dt, W, scratch)

    robot = Robot.packaged("servicer_7dof", base="free")
    topo, body, g = robot.tree.topo, robot.tree.body, robot.gravity
    rng = np.random.default_rng(0)
    q = robot.neutral()
    q[robot.nq - robot.n_joints:] = rng.uniform(-1.0, 1.0, robot.n_joints)
    v, a, tau = rng.normal(size=(3, robot.nv)) * 0.1
    W = sp.make_workspace(topo.shape[0])
    out = np.zeros(robot.nv)
    H = np.zeros((robot.nv, robot.nv))
    scratch = np.zeros(sp.rk4_scratch_size(robot.nq, robot.nv))

    def best(fn, n):
        fn(1)
        times = []
        for _ in range(REPEAT):
            t0 = time.perf_counter()
            fn(n)
            times.append(time.perf_counter() - t0)
        return min(times) / n

    res = {
        "aba": best(lambda n: aba_loop(topo, body, g, q, v, tau, W, out, n), N_CALLS),
        "rnea": best(lambda n: rnea_loop(topo, body, g, q, v, a, W, out, n), N_CALLS),
        "crba": best(lambda n: crba_loop(topo, body, q, W, H, n), N_CALLS),
    }
    qs, vs, held = q.copy(), v.copy(), np.zeros(robot.nv)
    res["rk4"] = best(lambda n: rk4_loop(topo, body, g, qs, vs, held, 1e-4, W, scratch, n),
                      N_CALLS // 4)
    for name in ("servicer", "paper"):
        sc = load_scenario(name)
        run(sc, "ctc", t_final=0.1)   # compiled (warm cache: loaded)
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            run(sc, "ctc", t_final=10.0)
            times.append(time.perf_counter() - t0)
        res[f"{name} ctc 10 s"] = min(times)
    return res


def compare(a: str, b: str, rounds: int, caches: list[str] | None = None) -> None:
    caches = dict(zip((a, b), caches or [tempfile.mkdtemp(prefix="bench-sig-") for _ in "ab"]))

    def one(src):
        env = {**os.environ, "PYTHONPATH": str(Path(src).resolve()),
               "NUMBA_CACHE_DIR": caches[src], "SPACEARM_COMPILE_NOTICE": "0"}
        out = subprocess.run([sys.executable, __file__], env=env, capture_output=True,
                             text=True, check=True).stdout
        return json.loads(out.strip().splitlines()[-1])

    for src in (a, b):   # warm the caches
        one(src)
    best: dict[str, dict[str, float]] = {a: {}, b: {}}
    for _ in range(rounds):
        for src in (a, b):
            for k, v in one(src).items():
                best[src][k] = min(best[src].get(k, float("inf")), v)
    print(f"A = {a}\nB = {b}\n{'':<18}{'A':>12}{'B':>12}{'B / A':>8}")
    for k in best[a]:
        ta, tb = best[a][k], best[b][k]
        unit, f = ("us", 1e6) if ta < 1e-2 else ("s", 1.0)
        flag = "  > 5 % slower" if tb / ta > 1.05 else ""
        print(f"{k:<18}{ta * f:>10.3f}{unit:>2}{tb * f:>10.3f}{unit:>2}{tb / ta:>8.3f}{flag}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--compare", nargs=2, metavar=("A_SRC", "B_SRC"))
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--caches", nargs=2, metavar=("A_CACHE", "B_CACHE"),
                   help="NUMBA_CACHE_DIR of each tree (default: two new ones)")
    args = p.parse_args()
    if args.compare:
        compare(*args.compare, args.rounds, args.caches)
    else:
        print(json.dumps(measure()))


if __name__ == "__main__":
    main()
