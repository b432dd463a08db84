"""Where a whole workload spends its compiled time, by numba function: samples of
the software clock (``perf record -e cpu-clock``; this VM exposes no hardware
counters) mapped onto every compiled function of the process.

A child process compiles the workload into an empty numba cache (so that every
library keeps its LLVM module and lists its functions), writes each function's
address (the functions of every dispatcher's module, and the entry of every
overload: the algorithms the kernels call through slots run from their own
library), then runs the workload; ``perf`` samples it for ``--seconds``; each
sample goes to the function that starts below it.  Inlined code counts for the
function it was inlined into.  The first run compiles everything (about a
minute for the servicer).

Workloads: ``servicer-env`` (``Tracking-v0`` x 1024 on the free-flying servicer,
one thread), ``servicer-batch`` (``simulate_batch`` of the servicer's CTC, four
2 s runs, one thread), ``paper-nsmctc`` (``simulate`` of the paper's arm with
NSMCTC, 10 s).

Run: ``python benchmarks/profile_functions.py servicer-env [--seconds 5] [--top 15]``
(needs ``perf``; ``perf_event_paranoid`` <= 2 for a user's own process).
"""

from __future__ import annotations

import argparse
import bisect
import collections
import gc
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from profile_step import profiler_options, sampled_addresses  # (a sibling script)

SPAN = 0x40000   # a sample this far past a function's start is not counted as its


def _workload(name: str):
    """A callable that runs one round of the workload (compiled and warm)."""
    import numba
    import numpy as np

    import spacearm as sa

    numba.set_num_threads(1)
    if name == "servicer-env":
        from spacearm.envs.vector import TrackingVectorEnv
        env = TrackingVectorEnv(num_envs=1024, robot=sa.Robot.packaged("servicer_7dof",
                                                                        base="free"))
        a = np.zeros((env.num_envs, env.task.n_joints))
        env.reset(seed=0)

        def run():
            for _ in range(10):
                env.step(a)
    elif name == "servicer-batch":
        robot = sa.Robot.packaged("servicer_7dof", base="free")
        ref = sa.Sine(offset=0.17, amplitude=0.3, period=10.0, phase=0.0)
        ctrl = sa.CTC(model=robot, kp=25.0, kd=10.0)

        def run():
            sa.simulate_batch([robot] * 4, [ctrl] * 4, ref, 2.0, dt=1e-3, parallel=False,
                              log_every=1000)
    elif name == "paper-nsmctc":
        from spacearm.scenarios import load_scenario
        from spacearm.scenarios import run as run_scenario
        sc = load_scenario("paper-1khz")

        def run():
            run_scenario(sc, "nsmctc", t_final=10.0)
    else:
        raise SystemExit(f"profile_functions.py: workload: expected servicer-env, "
                         f"servicer-batch or paper-nsmctc, got {name!r}")
    run()
    return run


def _functions() -> list[tuple[int, str]]:
    """(address, mangled name) of every compiled function in the process."""
    from numba.core.dispatcher import Dispatcher
    seen, out = set(), []
    for obj in gc.get_objects():
        if not isinstance(obj, Dispatcher):
            continue
        for cres in obj.overloads.values():
            lib = cres.library
            try:
                out.append((lib.get_pointer_to_function(cres.fndesc.llvm_func_name),
                            cres.fndesc.llvm_func_name))
            except Exception:   # (a library without that symbol: nothing to map)
                pass
            if id(lib) in seen:
                continue
            seen.add(id(lib))
            for fn in lib._final_module.functions:
                if not fn.is_declaration:
                    address = lib.get_pointer_to_function(fn.name)
                    if address:
                        out.append((address, fn.name))
    return sorted(set(out))


def child(args) -> None:
    run = _workload(args.workload)
    dump = Path(args.dump)
    (dump / "functions.json").write_text(json.dumps(_functions()))
    (dump / "ready").write_text(str(os.getpid()))
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < args.seconds + 30.0 and not (dump / "done").exists():
        run()


def readable(mangled: str) -> str:
    """``spacearm.models.spatial.crba`` from numba's mangled name (its C++-style
    nested name: length-prefixed parts; numba writes ``<``, ``>`` as _3c, _3e)."""
    m = re.search(r"_ZN(.*)", mangled)
    if not m:
        return mangled
    rest, parts = m.group(1), [mangled[:m.start()].rstrip(".")] if m.start() else []
    while (d := re.match(r"(\d+)", rest)):
        n = int(d.group(1))
        parts.append(rest[len(d.group(1)):len(d.group(1)) + n])
        rest = rest[len(d.group(1)) + n:]
    name = ".".join(parts) or mangled
    # (only the escapes of <locals>-style names: a plain underscore stays one)
    return re.sub(r"_(3c|3e|2e)", lambda h: chr(int(h.group(1), 16)), name)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("workload", choices=("servicer-env", "servicer-batch", "paper-nsmctc"))
    profiler_options(ap, top=15)
    args = ap.parse_args(argv)
    if args.child:
        child(args)
        return
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(dump / "numba-cache")}
        proc = subprocess.Popen([sys.executable, __file__, args.workload, "--seconds",
                                 str(args.seconds), "--child", "--dump", tmp], env=env)
        while not (dump / "ready").exists():
            if proc.poll() is not None:
                raise SystemExit("profile_functions.py: the workload's process ended early")
            time.sleep(0.5)
        data = dump / "perf.data"
        subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "5000", "-p",
                        str(proc.pid), "-o", str(data), "--", "sleep", str(args.seconds)],
                       check=True)
        (dump / "done").write_text("")
        proc.wait()
        ips = sampled_addresses(data)
        functions = json.loads((dump / "functions.json").read_text())
    starts = [a for a, _ in functions]
    counts = collections.Counter()
    for x in ips:
        k = bisect.bisect_right(starts, x) - 1
        counts[readable(functions[k][1]) if k >= 0 and x - starts[k] < SPAN
               else "(outside numba's code)"] += 1
    total = sum(counts.values())
    print(f"{args.workload}: {total} samples over {args.seconds:g} s")
    for name, n in counts.most_common(args.top):
        print(f"{100 * n / max(total, 1):5.1f}%  {name}")


if __name__ == "__main__":
    main()
