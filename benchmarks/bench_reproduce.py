"""Wall time of ``spacearm reproduce`` against its budgets (issue 21).

Budgets: ``spacearm reproduce`` <= 20 s with a warm numba cache and <= 45 s
with a cold one (an empty ``NUMBA_CACHE_DIR``), ``spacearm reproduce
--sensitivity`` <= 5 min (warm).  Each command runs in a fresh process into a
temporary directory; the warm figure is the best of ``--repeats`` runs after
one run that fills the cache.  The load average is printed beside every
figure: on a shared machine the wall time is not the command's own, so the
figures count only when the load average stays below the number of cores.

Run: ``python benchmarks/bench_reproduce.py`` (about 7 minutes);
``--no-sensitivity`` and ``--no-cold`` leave those out.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

BUDGETS = {"warm": 20.0, "cold": 45.0, "sensitivity": 300.0}  # [s]


def _run(args: list[str], env: dict | None = None) -> float:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "spacearm.cli", "reproduce", "--out",
                        os.path.join(out, "r"), *args], check=True, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t0


def _line(what: str, seconds: float) -> str:
    ok = "met" if seconds <= BUDGETS[what] else "MISSED"
    return (f"{what:12s} {seconds:7.1f} s  (budget {BUDGETS[what]:g} s: {ok}; load average "
            f"{', '.join(f'{v:.1f}' for v in os.getloadavg())})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-cold", action="store_true")
    ap.add_argument("--no-sensitivity", action="store_true")
    a = ap.parse_args()
    _run([])   # fill the cache
    print(_line("warm", min(_run([]) for _ in range(a.repeats))), flush=True)
    if not a.no_cold:
        with tempfile.TemporaryDirectory() as cache:
            print(_line("cold", _run([], env={**os.environ, "NUMBA_CACHE_DIR": cache})),
                  flush=True)
    if not a.no_sensitivity:
        print(_line("sensitivity", _run(["--sensitivity"])), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
