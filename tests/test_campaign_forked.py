"""The local backend's forked copies for the capture kinds (campaign/backends.py):
a 3-D capture's chunk is driven from Python, so the local backend runs the
chunks after the first in forked copies of the process, one per core.

Checked against the chunks run one after another in this process (the same
rows, bit for bit), with a copy SIGKILLed before it delivers anything (its
chunks are run by the parent: the same rows), and through the command line:
SIGINT while the copies run ends the command with one line, leaves no copy
alive, and --resume completes the campaign with the rows of an undisturbed
run.  The campaign is tiny: the packaged capture-3d with one joint law,
three samples of one chunk each.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from hostile import alive, children, one_line

import spacearm
from spacearm.campaign import load_campaign, run_chunk

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux")]

SRC = str(Path(spacearm.__file__).resolve().parents[1])
TIMEOUT = 240.0   # [s] a cold numba cache compiles the capture's kernels first
CAMPAIGN = """
[campaign]
name = "forked-3d"
scenario = "capture-3d"
controllers = ["ctc"]
samples = 3
seed = 2

[vary]
"target.rate_deg_s" = { dist = "uniform", low = 1.5, high = 3.0 }
"contact.stiffness" = { dist = "uniform", low = 4e4, high = 6e4 }
"""

# run in a fresh interpreter (no numba threading layer started, as in the
# command), counting the forks; ``kill_first``: the first copy is SIGKILLed
# before it runs anything
SCRIPT = textwrap.dedent("""
    import os, pickle, signal, sys
    from spacearm.campaign import backends, load_campaign
    camp = load_campaign(sys.argv[1])
    forks = []
    real = backends.fork_child
    def counted(work):
        if sys.argv[3] == "kill_first" and not forks:
            work = lambda: os.kill(os.getpid(), signal.SIGKILL)
        child = real(work)
        forks.append(child.pid)
        return child
    backends.fork_child = counted
    rows = {}
    backends.LocalBackend().run(camp, [(0, 1), (1, 2), (2, 3)],
                                lambda a, b, t: rows.__setitem__((a, b), t))
    with open(sys.argv[2], "wb") as fh:
        pickle.dump((rows, len(forks)), fh)
""")


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", ""),
            "PYTHONFAULTHANDLER": "1"}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """(campaign file, the chunks' rows run one after another in this process)."""
    d = tmp_path_factory.mktemp("forked")
    path = d / "forked.toml"
    path.write_text(CAMPAIGN)
    camp = load_campaign(path)
    return path, {(i, i + 1): run_chunk(camp, i, i + 1) for i in range(3)}


def _forked(path: Path, tmp_path: Path, mode: str) -> tuple[dict, int]:
    out = tmp_path / "rows.pkl"
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(path), str(out), mode],
                         env=_env(), capture_output=True, text=True, timeout=TIMEOUT)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    with open(out, "rb") as fh:
        return pickle.load(fh)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: no copies")
def test_the_forked_copies_give_the_rows_of_one_process(campaign, tmp_path):
    path, alone = campaign
    rows, forks = _forked(path, tmp_path, "plain")
    assert forks == min(2, len(os.sched_getaffinity(0)))   # the first chunk ran in the parent
    assert rows.keys() == alone.keys()
    for ab, table in alone.items():
        assert rows[ab].equals(table), ab


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: no copies")
def test_a_copy_killed_before_it_delivers_leaves_its_chunks_to_the_parent(campaign, tmp_path):
    path, alone = campaign
    rows, forks = _forked(path, tmp_path, "kill_first")
    assert forks >= 1 and rows.keys() == alone.keys()
    for ab, table in alone.items():
        assert rows[ab].equals(table), ab


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: no copies")
def test_sigint_while_the_copies_run_then_resume(campaign, tmp_path):
    path, alone = campaign
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "spacearm", "campaign", str(path), "--out", str(out),
           "--chunk", "1"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + TIMEOUT
    kids: list[int] = []
    while time.monotonic() < end and not kids and proc.poll() is None:
        kids = [k for k in children(proc.pid) if alive(k)]
        time.sleep(0.01)
    if not kids:
        proc.kill()
        pytest.fail(f"no forked copy seen (code {proc.poll()}): {proc.stderr.read()}")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in one_line(err) and "--resume" in err
    time.sleep(0.2)
    assert not [k for k in kids if alive(k)]
    res = subprocess.run(cmd + ["--resume"], env=_env(), capture_output=True, text=True,
                         timeout=TIMEOUT)
    assert res.returncode == 0, res.stderr
    rows = pq.read_table(out / "samples.parquet")
    expected = pa.concat_tables([alone[(i, i + 1)] for i in range(3)])
    got = rows.sort_by([("sample", "ascending"), ("controller", "ascending")])
    want = expected.sort_by([("sample", "ascending"), ("controller", "ascending")])
    assert got.to_pydict() == want.to_pydict()
