"""numba's on-disk cache: a warm-cache run gives the fresh compile's bits, and a
change to a kernel's source invalidates every cached part (numba itself checks
only the cached function's own file; ``spacearm._jit.version`` covers the
rest).

Each step runs in a process of its own on a copy of the package and an empty
``NUMBA_CACHE_DIR``; the probe is one of the shared compiled parts every
kernel links (the fixed-base model call), a second or two to compile, whose
dispatcher counts its cache hits and misses.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import spacearm

PROBE = """
import json
import numpy as np
from spacearm._jit import version
from spacearm.models import FixedBaseArm
from spacearm.models.backends import _model_call

arm = FixedBaseArm()
backend = arm.backend
fn = _model_call(backend.code, version())
model = backend.model(arm.topology, arm.model_params, np.zeros(arm.model_work_size()))
out = np.zeros(2)
fn(model, np.array([0.3, -0.7]), np.array([0.2, 0.1]), np.array([1.0, -2.0]),
   np.array([0.5, 0.4]), out)
print(json.dumps({"out": out.tobytes().hex(), "hits": sum(fn.stats.cache_hits.values()),
                  "misses": sum(fn.stats.cache_misses.values())}))
"""


def test_a_kernel_source_change_invalidates_the_disk_cache(tmp_path):
    pkg = tmp_path / "src"
    shutil.copytree(Path(spacearm.__file__).parent, pkg / "spacearm",
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(pkg), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def probe() -> dict:
        done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                              text=True, timeout=600, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout.strip().splitlines()[-1])

    fresh = probe()
    assert (fresh["misses"], fresh["hits"]) == (1, 0)   # an empty cache: compiled
    warm = probe()
    assert (warm["misses"], warm["hits"]) == (0, 1)     # loaded from the disk
    assert warm["out"] == fresh["out"]                  # the same bits as the fresh compile
    # a file the kernels are not compiled from: the cache stays valid
    with open(pkg / "spacearm" / "plots.py", "a") as fh:
        fh.write("\n# not part of any kernel\n")
    assert probe()["hits"] == 1
    # the kernel's source changes (here a comment: numba cannot know it is one)
    with open(pkg / "spacearm" / "simulation" / "kernel.py", "a") as fh:
        fh.write("\n# a changed kernel\n")
    changed = probe()
    assert (changed["misses"], changed["hits"]) == (1, 0)   # compiled afresh
    assert changed["out"] == fresh["out"]
