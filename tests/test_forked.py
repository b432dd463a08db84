"""Work in a forked copy of the process (output.fork_child): done, failed,
ended by the parent, gone with the parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from spacearm import output

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie of ours is not alive either
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_the_copy_does_the_work_and_leaves_the_parent_alone(tmp_path):
    seen = []

    def work():
        seen.append("child")
        (tmp_path / "done").write_text(str(os.getpid()))

    child = output.fork_child(work)
    assert child.wait(timeout=30) == 0
    assert int((tmp_path / "done").read_text()) == child.pid != os.getpid()
    assert seen == []   # the copy's memory is its own


def test_a_failure_is_an_exit_code_without_traceback(capfd):
    def work():
        raise RuntimeError("boom")

    child = output.fork_child(work)
    assert child.wait(timeout=30) == 1
    assert "Traceback" not in capfd.readouterr().err


def test_end_children_ends_a_running_copy():
    child = output.fork_child(lambda: time.sleep(60))
    output.end_children(timeout=5.0)
    # ended by the SIGTERM of end_children, not by its own sleep or the SIGKILL fallback
    # (how long it took is the benchmarks' business, not a test's)
    assert child.poll() == -signal.SIGTERM
    assert not _alive(child.pid)


def test_the_copy_ends_when_its_parent_is_killed(tmp_path):
    pid_file = tmp_path / "pid"
    script = textwrap.dedent(f"""
        import os, signal, time
        from spacearm import output
        child = output.fork_child(lambda: time.sleep(60))
        open({str(pid_file)!r}, "w").write(str(child.pid))
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    subprocess.run([sys.executable, "-c", script], timeout=60,
                   env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    pid = int(pid_file.read_text())
    end = time.monotonic() + 10.0
    while _alive(pid) and time.monotonic() < end:
        time.sleep(0.1)
    assert not _alive(pid)
