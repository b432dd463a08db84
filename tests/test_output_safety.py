"""spacearm.output: all at once or not at all, nothing deleted that the command
did not write, no staging directory or child process left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from hostile import snapshot, stages
from hypothesis import given
from hypothesis import strategies as st

from spacearm.output import (
    MAX_NAME_BYTES,
    Interrupted,
    safe_name,
    signals,
    staged_output,
    start_child,
    write_file,
)
from spacearm.validation import SpacearmError


def test_a_new_directory_appears_only_with_its_files(tmp_path):
    out = tmp_path / "a" / "b" / "out"
    with staged_output(out) as stage:
        (stage / "x.txt").write_text("x")
        assert not (tmp_path / "a").exists()  # nothing created before the end
    assert (out / "x.txt").read_text() == "x"
    assert stages(tmp_path) == []


@pytest.mark.parametrize("error", [RuntimeError("boom"), Interrupted(signal.SIGTERM),
                                   KeyboardInterrupt()])
def test_an_error_leaves_no_directory_and_no_stage(tmp_path, error):
    out = tmp_path / "a" / "out"
    with pytest.raises(type(error)):
        with staged_output(out) as stage:
            (stage / "half.png").write_text("half")
            raise error
    assert list(tmp_path.iterdir()) == []


def test_an_existing_directory_keeps_what_is_not_ours(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "metrics.json").write_text("old")
    with staged_output(out) as stage:
        (stage / "metrics.json").write_text("new")
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "metrics.json").read_text() == "new"
    assert stages(tmp_path) == []


@pytest.mark.parametrize("kind", ["dir", "link", "fifo"])
def test_only_regular_files_are_replaced(tmp_path, kind):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("keep")
    target = out / "metrics.json"
    if kind == "dir":
        (target / "inside").mkdir(parents=True)
        (target / "inside" / "data").write_text("precious")
    elif kind == "link":
        (tmp_path / "real.json").write_text("precious")
        target.symlink_to(tmp_path / "real.json")
    else:
        os.mkfifo(target)
    before = snapshot(tmp_path)
    with pytest.raises(SpacearmError, match=f"{target}"):
        with staged_output(out) as stage:
            (stage / "keep2.txt").write_text("ours")  # nothing moved when one is refused
            (stage / "metrics.json").write_text("new")
    assert snapshot(tmp_path) == before


def test_a_child_process_ends_with_the_block(tmp_path):
    with pytest.raises(RuntimeError):
        with staged_output(tmp_path / "out"):
            proc = start_child([sys.executable, "-c", "import time; time.sleep(60)"])
            raise RuntimeError("boom")
    assert proc.poll() is not None


def test_sigterm_becomes_an_exception_and_cleans_up(tmp_path):
    out = tmp_path / "out"
    before = signal.getsignal(signal.SIGTERM)
    with signals(), pytest.raises(Interrupted) as exc:
        with staged_output(out) as stage:
            (stage / "half.png").write_text("half")
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs between bytecodes
                pass
    assert exc.value.signum == signal.SIGTERM
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is before   # the handler it replaced, restored


def test_write_file_replaces_a_regular_file_atomically(tmp_path):
    target = tmp_path / "t.toml"
    target.write_text("old")
    write_file(target, "new")
    assert target.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["t.toml"]


def test_write_file_refuses_a_symlink(tmp_path):
    (tmp_path / "real").write_text("precious")
    (tmp_path / "t.toml").symlink_to(tmp_path / "real")
    with pytest.raises(SpacearmError, match="symbolic link"):
        write_file(tmp_path / "t.toml", "new")
    assert (tmp_path / "real").read_text() == "precious"


@given(st.text(min_size=0, max_size=400))
def test_safe_name_is_a_plain_file_name(text):
    name = safe_name(text)
    assert name and name not in (".", "..")
    assert "/" not in name and "\\" not in name and "\x00" not in name
    assert not name.startswith(".") and ".." not in name
    assert all(ch.isprintable() and not ch.isspace() for ch in name)
    assert len(name.encode("utf-8")) <= MAX_NAME_BYTES
    assert safe_name(name) == name  # a clean name stays as it is


@pytest.mark.parametrize("text, expected", [
    ("paper", "paper"), ("../../etc/passwd", "etc_passwd"), ("a/b\\c", "a_b_c"),
    ("line\nbreak", "line_break"), ("", "scenario"), ("..", "scenario"),
    ("é" * 200, "é" * 50),
])
def test_safe_name_examples(text, expected):
    assert safe_name(text) == expected


def test_children_are_reaped_when_the_block_succeeds(tmp_path):
    """end_children reaps: no zombie remains after the block."""
    with staged_output(tmp_path / "out"):
        proc = start_child([sys.executable, "-c", "pass"], stdout=subprocess.DEVNULL)
    assert proc.returncode is not None
    assert Path(tmp_path / "out").is_dir()


def test_a_reference_overflowing_between_the_load_checks_names_its_keys(monkeypatch):
    """The load samples the reference on a grid; an overflow the grid misses
    still becomes an error naming the trajectory's keys, not a warning."""
    import numpy as np

    from spacearm.scenarios import Scenario, ScenarioError, load_scenario, run
    from spacearm.trajectories import Trajectory

    class Spike(Trajectory):
        def evaluate(self, t):
            t = np.atleast_1d(np.asarray(t, float))
            q = np.zeros((t.size, 2))
            q[t > 0.0] = np.inf
            return q, q.copy(), q.copy()

    sc = load_scenario("paper")
    monkeypatch.setattr(Scenario, "reference", lambda self, name=None: Spike())
    with pytest.raises(ScenarioError, match=r"\[trajectory.sine\] offset_deg, amplitude_deg"):
        run(sc, "ctc", t_final=0.01)


def test_a_signal_during_a_numba_compilation_is_held_until_it_ends(tmp_path):
    """SIGTERM sent from inside numba's compiler (a compiler pass, the compiler
    lock held): the handler must not raise there (LLVM calls back into Python
    through ctypes, where an exception is swallowed and leaves LLVM objects
    freed twice: the SIGSEGV after SIGTERM).  The Interrupted comes when the
    lock is released, from no frame of numba's passes or of llvmlite, and the
    function is compiled whole."""
    import traceback

    import numba
    from numba.core import event

    sent = []

    class SendOnce(event.Listener):
        def on_start(self, ev):
            if not sent:
                sent.append(True)
                os.kill(os.getpid(), signal.SIGTERM)

        def on_end(self, ev):
            pass

    def f(x):
        return x * 2.0 + 1.0

    fn = numba.njit(f)
    frames = []
    with signals(), pytest.raises(Interrupted):
        try:
            with event.install_listener("numba:run_pass", SendOnce()):
                fn(1.0)
                for _ in range(1000):   # where a signal sent after the compile lands
                    pass
        except Interrupted as exc:
            frames = [fs.filename for fs in traceback.extract_tb(exc.__traceback__)]
            raise
    assert sent and frames
    assert not any("llvmlite" in f or "compiler_machinery" in f or "typed_passes" in f
                   for f in frames), frames
    assert len(fn.overloads) == 1   # compiled whole, then interrupted
    assert fn(2.0) == 5.0


def test_an_interrupt_inside_c_code_is_still_an_interrupt(monkeypatch, capsys):
    """A signal that lands in an extension module's initialisation comes out
    as ImportError("initialization failed") with the interrupt as its cause
    (seen in a loop of the interrupt tests): one line, exit 128 + signal."""
    from spacearm import cli
    from spacearm.commands import robot
    from spacearm.output import Interrupted

    def run(args):
        try:
            raise Interrupted(signal.SIGTERM)
        except Interrupted as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(robot, "run", run)
    assert cli.main(["robot", "info"]) == 128 + signal.SIGTERM
    err = capsys.readouterr().err
    assert err == "spacearm robot: interrupted (SIGTERM)\n"
    # an error that no interrupt caused is not one
    def broken(args):
        raise ImportError("no module named x")
    monkeypatch.setattr(robot, "run", broken)
    with pytest.raises(ImportError):
        cli.main(["robot", "info"])
