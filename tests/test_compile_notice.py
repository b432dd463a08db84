"""The compile notice and ``spacearm warmup``: one line on stderr when (and
only when) numba compiles, even without a terminal; warmup compiles ahead."""

import os
import subprocess
import sys

import pytest

NOTICE = "spacearm: compiling the simulator for two_link / PD (first run only, about"


def _spacearm(args, cache, cwd):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "SPACEARM_COMPILE_NOTICE": "1"}
    return subprocess.run([sys.executable, "-m", "spacearm", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("numba-cache")


def test_a_cold_run_says_it_compiles_and_a_warm_one_does_not(cache, tmp_path):
    args = ["simulate", "--controller", "pd", "--t-final", "0.01", "--out", "r"]
    cold = _spacearm(args, cache, tmp_path)       # stderr is a pipe, not a terminal
    assert cold.returncode == 0, cold.stderr
    assert cold.stderr.count(NOTICE) == 1
    # the compile's duration is kept beside numba's cache for the next estimate
    assert (cache / "spacearm-compile-times.json").is_file()
    warm = _spacearm(args, cache, tmp_path)
    assert warm.returncode == 0, warm.stderr
    assert "compiling" not in warm.stderr


def test_warmup_compiles_ahead_and_refuses_bad_names(cache, tmp_path):
    up = _spacearm(["warmup", "--controller", "CTC"], cache, tmp_path)   # PD's is made
    assert up.returncode == 0, up.stderr
    assert "paper / ctc: ready" in up.stdout
    assert up.stderr.count(NOTICE.replace("PD", "CTC")) == 1
    after = _spacearm(["simulate", "--controller", "ctc", "--t-final", "0.01", "--out", "r"],
                      cache, tmp_path)
    assert after.returncode == 0 and "compiling" not in after.stderr
    bad = _spacearm(["warmup", "--robot", "servicer7dof"], cache, tmp_path)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "did you mean 'servicer_7dof'" in bad.stderr
