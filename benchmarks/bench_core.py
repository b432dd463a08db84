"""The core against another checkout of spacearm, in one sitting: nothing slower.

Runs the same measurements in child processes, one per checkout (``--baseline
SRC`` is the ``src`` folder of the other version, e.g. a ``git worktree`` of
the commit before a refactor; the current one is this repository's), A, B, A,
B, ... interleaved, and reports the best of each with the ratio B/A:

* ``simulate`` of every controller on the paper's arm (scenario ``paper``,
  10 s at 0.1 ms: 100 000 control steps) and on the servicer (scenario
  ``servicer``, 10 s at 1 ms): ns per control step, the call's fixed cost
  (a one-sample run) removed;
* the compiled step of each controller alone (``experiments.cost``): ns;
* ``Tracking-v0``'s vector environment (1024 environments, the paper's arm)
  and ``Capture-v0``'s (256): environment steps per second;
* the import of the package (``import_s``).

Each child uses its own numba cache (the checkouts' ``__pycache__``), warmed
by a first round that is not counted.  Usage::

    git worktree add --detach /tmp/base <commit>
    python benchmarks/bench_core.py --baseline /tmp/base/src [--rounds 3]

Writes ``benchmarks/results/core.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"

CHILD = r"""
import json, sys, time
t_import = time.perf_counter()
import numpy as np
import spacearm
from spacearm.scenarios import load_scenario, run
from spacearm.experiments.cost import cost_per_step
t_import = time.perf_counter() - t_import
out = {"import_s": t_import}

def best(fn, n):
    b = float("inf")
    for _ in range(n):
        t = time.perf_counter(); fn(); b = min(b, time.perf_counter() - t)
    return b

for scen, reps in (("paper", 3), ("servicer", 3)):
    sc = load_scenario(scen)
    for name in ("pd", "ctc", "smc", "nsmctc"):
        ts = sc.sample_time
        run(sc, name, t_final=10.0, log_every=100000)     # compiled / loaded
        full = best(lambda: run(sc, name, t_final=10.0, log_every=100000), reps)
        one = best(lambda: run(sc, name, t_final=ts, log_every=1), reps)
        out[f"{scen}/{name}_ns_per_step"] = (full - one) / round(10.0 / ts) * 1e9
cost = cost_per_step(load_scenario("paper"), t_final=1.0, repeats=5)
for name, ns in cost["ns_per_step"].items():
    out[f"step/{name}_ns"] = ns

import gymnasium as gym
for env_id, kw, n in (("spacearm/Tracking-v0", {"scenario": "paper-uncertain",
                        "base_controller": "ctc", "periods_per_step": 10}, 1024),
                      ("spacearm/Capture-v0", {"base_controller": "ctc"}, 256)):
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    venv.reset(seed=0)
    a = np.zeros((n,) + venv.single_action_space.shape)
    venv.step(a)
    steps = 50
    t = best(lambda: [venv.step(a) for _ in range(steps)], 3)
    out[f"env/{env_id.split('/')[1]}_steps_per_s"] = n * steps / t
print(json.dumps(out))
"""


def child(src: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    r = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                       check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", type=Path, required=True, help="the other checkout's src/")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", type=Path, default=HERE / "results" / "core.json")
    args = ap.parse_args()
    versions = {"baseline": args.baseline.resolve(), "current": SRC}
    for src in versions.values():   # warm the caches (compiles), not counted
        child(src)
    rounds: dict[str, list[dict]] = {k: [] for k in versions}
    for _ in range(args.rounds):
        for name, src in versions.items():
            rounds[name].append(child(src))
    keys = list(rounds["current"][0])
    rows = {}
    for k in keys:
        higher_better = k.endswith("per_s")
        pick = max if higher_better else min
        a = pick(r[k] for r in rounds["baseline"])
        b = pick(r[k] for r in rounds["current"])
        rows[k] = {"baseline": a, "current": b, "ratio": b / a}
    print(f"{'measure':<40}{'baseline':>14}{'current':>14}{'current/baseline':>18}")
    for k, v in rows.items():
        print(f"{k:<40}{v['baseline']:>14.4g}{v['current']:>14.4g}{v['ratio']:>18.3f}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M"),
                                     "load": os.getloadavg(), "baseline": str(args.baseline),
                                     "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
