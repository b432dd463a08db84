"""Say when numba compiles, and how long it will take.

The first run of a (plant backend, controller, model backend) combination
compiles its kernel: seconds for the paper's arm, tens of seconds for a URDF
tree.  Later runs, in any process, load it from numba's disk cache.
:func:`announced` wraps the calls that may compile: on numba's first compile
event inside it (a cache miss, nothing else), it writes one line to stderr,
terminal or not::

    spacearm: compiling the simulator for servicer_7dof / CTC (first run only, about 40 s)

and, when the compile is over, records how long it took, so that the next
estimate of the same combination (after an upgrade, a cleared cache) is that
figure.  The first estimate comes from :data:`TYPICAL_S`, measured by
``benchmarks/bench_compile.py``.  ``spacearm warmup`` compiles ahead.
``SPACEARM_COMPILE_NOTICE=0`` in the environment silences the line (the
durations are still recorded).
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from numba.core import config, event

# typical cold compile of one kernel [s] by plant backend (its name), on this
# project's 2-core machine (benchmarks/README.md, "Compile time"); NSMCTC's
# network adds about two thirds
TYPICAL_S = {"two-link closed form, fixed base": 8.0,
             "two-link closed form, planar floating base": 10.0,
             "planar tree": 30.0, "spatial tree": 40.0}
CONTROLLER_FACTOR = {"PD": 0.5, "NSMCTC": 1.7}

_said: set[str] = set()
_lock = threading.Lock()


def _record_path() -> Path:
    """Where the measured compile times are kept: beside numba's cache."""
    root = Path(config.CACHE_DIR) if config.CACHE_DIR else Path(__file__).parent / "__pycache__"
    return root / "spacearm-compile-times.json"


def _records() -> dict:
    try:
        data = json.loads(_record_path().read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _record(key: str, seconds: float) -> None:
    """Keep ``seconds`` for ``key``; a cache folder that cannot be written is
    not the user's problem (the estimate stays the typical one)."""
    path = _record_path()
    data = _records()
    data[key] = round(seconds, 1)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)


def estimate(backend: str, controller: str) -> float:
    """Seconds a cold compile of this combination takes: the last measured, else typical."""
    key = f"{backend}/{controller}"
    last = _records().get(key)
    if isinstance(last, (int, float)) and last > 0:
        return float(last)
    typical = TYPICAL_S.get(backend.removesuffix(", step"), 40.0)
    return typical * CONTROLLER_FACTOR.get(controller, 1.0)


def _rounded(seconds: float) -> str:
    return f"{max(1, round(seconds))} s" if seconds < 20 else f"{5 * round(seconds / 5)} s"


class _FirstCompile(event.Listener):
    def __init__(self, line: str):
        self.line = line
        self.started = None
        self.waited = False   # for a copy compiling ahead (no compile of its own)

    def on_start(self, ev):
        if self.started is None:
            self.started = time.perf_counter()
            if os.environ.get("SPACEARM_COMPILE_NOTICE", "1") == "0":
                return
            with _lock:
                sys.stderr.write(self.line + "\n")
                sys.stderr.flush()

    def on_end(self, ev):
        pass


@contextmanager
def announced(what: str, backend: str, controller: str):
    """Around a call that may compile the kernel of (``backend``,
    ``controller``): one line on stderr if numba compiles inside, once per
    process and combination; the compile's duration recorded."""
    key = f"{backend}/{controller}"
    if key in _said:
        yield
        return
    line = (f"spacearm: compiling the {what} (first run only, about "
            f"{_rounded(estimate(backend, controller))})")
    listener = _FirstCompile(line)
    _ACTIVE.append(listener)
    try:
        with event.install_listener("numba:compile", listener):
            yield
    finally:
        _ACTIVE.remove(listener)
    _said.add(key)   # compiled or loaded: in memory for the rest of the process
    if listener.started is not None and not listener.waited:
        _record(key, time.perf_counter() - listener.started)


_ACTIVE: list[_FirstCompile] = []


def waiting() -> None:
    """Inside :func:`announced`: this process waits for a forked copy that
    compiles the kernel ahead (:func:`spacearm.simulation.kernel.likely_next`),
    which numba's compile events do not show; say so as for a compile (the
    wait is not recorded as the compile's duration)."""
    if _ACTIVE and _ACTIVE[-1].started is None:
        _ACTIVE[-1].waited = True
        _ACTIVE[-1].on_start(None)
