"""Interrupts sent to running commands: SIGINT and SIGTERM end the command with
one line on stderr, no new directory, no staging directory, no child process,
and nothing of the user's touched.

Each case starts ``python -m spacearm`` in a process of its own, waits for the
phase to interrupt (a staging directory, or the second process of
``reproduce``), sends the signal and checks what is left.  Marked ``slow``
(a few seconds each); they run in the default test command.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hostile import alive, children, one_line, snapshot, stages

import spacearm

pytestmark = pytest.mark.slow

SRC = str(Path(spacearm.__file__).resolve().parents[1])
TIMEOUT = 240.0  # [s] a cold numba cache compiles the kernels first


def start(argv: list[str], cwd: Path, stdout=subprocess.DEVNULL) -> subprocess.Popen:
    # PYTHONFAULTHANDLER: a crash (one SIGSEGV after SIGTERM was seen once in CI,
    # 2026-12-15) prints the stacks of every thread into the failure's stderr
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "PYTHONFAULTHANDLER": "1"}
    return subprocess.Popen([sys.executable, "-m", "spacearm", *argv], cwd=cwd, env=env,
                            stdout=stdout, stderr=subprocess.PIPE, text=True)


def wait_for(cond, proc: subprocess.Popen, what: str):
    t_end = time.monotonic() + TIMEOUT
    while time.monotonic() < t_end:
        found = cond()
        if found:
            return found
        if proc.poll() is not None:
            pytest.fail(f"the command ended (code {proc.returncode}) before {what}: "
                        f"{proc.stderr.read()}")
        time.sleep(0.02)
    proc.kill()
    pytest.fail(f"no {what} within {TIMEOUT} s")


def finish(proc: subprocess.Popen, sig: int) -> str:
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the command did not end after the signal")
    assert proc.returncode == 128 + sig, err
    return one_line(err)


# a long write at a real 1 kHz loop (the packaged `paper` runs at 0.1 ms: 600 s of it
# would take 6e6 RK4 steps and a 1.1 GB CSV)
SIMULATE = ["simulate", "--scenario", "paper-1khz", "--t-final", "600", "--out", "out"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_while_writing_leaves_no_directory(tmp_path, sig):
    proc = start(SIMULATE, tmp_path)
    wait_for(lambda: stages(tmp_path), proc, "staging directory")
    line = finish(proc, sig)
    assert line.startswith("spacearm simulate: interrupted")
    assert list(tmp_path.iterdir()) == []


def test_interrupt_into_an_existing_directory_touches_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("the user's")
    (out / "metrics.json").write_text("{}")  # ours to replace, but only at the end
    before = snapshot(tmp_path)
    proc = start(SIMULATE, tmp_path)
    wait_for(lambda: stages(tmp_path), proc, "staging directory")
    finish(proc, signal.SIGTERM)
    assert snapshot(tmp_path) == before


def test_sigint_during_the_run_leaves_nothing(tmp_path):
    """Before the files are written (the run is in the compiled kernel, which
    returns to Python within a second), a SIGINT ends the command as cleanly."""
    proc = start(["simulate", "--scenario", "paper-1khz", "--t-final", "1200",
                  "--max-memory", "4G", "--out", "out"], tmp_path)
    time.sleep(4.0)
    if proc.poll() is not None:
        pytest.fail(proc.stderr.read())
    line = finish(proc, signal.SIGINT)
    assert "interrupted" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_reproduce_ends_its_second_process(tmp_path, sig):
    proc = start(["reproduce", "--out", "out"], tmp_path)
    kids = wait_for(lambda: children(proc.pid), proc, "second process")
    line = finish(proc, sig)
    assert line.startswith("spacearm reproduce: interrupted")
    t_end = time.monotonic() + 10
    while any(alive(k) for k in kids) and time.monotonic() < t_end:
        time.sleep(0.05)
    assert not any(alive(k) for k in kids)
    # a killed process cannot remove its staging folder; clear it so that the
    # other tests' "no stage folder left" checks see only their own
    for path in stages(tmp_path):
        shutil.rmtree(path, ignore_errors=True)
    assert list(tmp_path.iterdir()) == []


def test_mission_interrupted_in_its_figures(tmp_path):
    proc = start(["mission", "--controller", "ctc", "--out", "res/mission"], tmp_path)
    wait_for(lambda: stages(tmp_path), proc, "staging directory")
    finish(proc, signal.SIGTERM)
    assert list(tmp_path.iterdir()) == []


def test_tune_interrupted_while_tuning_writes_nothing(tmp_path):
    (tmp_path / "paper-tuned.toml").write_text("# the user's earlier result\n")
    before = snapshot(tmp_path)
    proc = start(["tune", "paper", "--max-nfev", "200", "--max-steps", "1e9"], tmp_path,
                 stdout=subprocess.PIPE)
    assert proc.stdout.readline().startswith("tuning NSMCTC")  # the tuning has begun
    time.sleep(1.0)
    line = finish(proc, signal.SIGTERM)
    assert line.startswith("spacearm tune: interrupted")
    assert snapshot(tmp_path) == before


def test_reproduce_killed_outright_still_ends_its_second_process(tmp_path):
    """SIGKILL gives the command no chance to clean up; its second process
    notices and ends by itself."""
    proc = start(["reproduce", "--out", "out"], tmp_path)
    kids = wait_for(lambda: children(proc.pid), proc, "second process")
    proc.kill()
    proc.wait(timeout=30)
    t_end = time.monotonic() + 10
    while any(alive(k) for k in kids) and time.monotonic() < t_end:
        time.sleep(0.05)
    assert not any(alive(k) for k in kids)
    # a killed process cannot remove its staging folder; clear it so that the
    # other tests' "no stage folder left" checks see only their own
    for path in stages(tmp_path):
        shutil.rmtree(path, ignore_errors=True)
