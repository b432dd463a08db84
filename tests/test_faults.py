"""Faults survived: a Dask worker or the scheduler lost, a SIGKILL mid-chunk or
during the final assembly, a full disk, not enough room, an output directory
that became read-only.  Each promise of the command line's "What every command
promises" (docs/cli.md) that names a fault is checked here.

The campaigns are tiny (a few samples of 0.3 s at 1 kHz); the undisturbed
reference run is made once for the module.  Files are compared byte for byte.
"""

from __future__ import annotations

import errno
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from hostile import cli, one_line, snapshot, stages

import spacearm
from spacearm.campaign import load_campaign, run_chunk

SRC = str(Path(spacearm.__file__).resolve().parents[1])
TIMEOUT = 240.0   # [s] generous: a slow, shared machine, a cold numba cache

CAMPAIGN = """
[campaign]
name = "faults"
scenario = "paper-1khz"
controllers = ["ctc", "smc"]
samples = 12
seed = 5

[vary]
"scenario.t_final" = { dist = "fixed", value = 0.3 }
"plant.mass_scale" = { dist = "uniform", low = [0.8, 0.8], high = [1.2, 1.3] }
"sensor.noise_q"   = { dist = "uniform", low = 0.0, high = 1e-3 }

[success]
rmse = { max = 0.02 }
"""


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", ""),
            "PYTHONFAULTHANDLER": "1"}


def _poll(cond, what: str, timeout: float = TIMEOUT, proc=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        found = cond()
        if found:
            return found
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the command ended (code {proc.returncode}) before {what}")
        time.sleep(0.05)
    pytest.fail(f"no {what} within {timeout} s")


def _chunks(out: Path) -> list[str]:
    d = out / "chunks"
    try:
        return sorted(p for p in os.listdir(d) if not p.startswith("."))
    except OSError:
        return []


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """(campaign file, bytes of the undisturbed samples.parquet)."""
    d = tmp_path_factory.mktemp("faults")
    path = d / "faults.toml"
    path.write_text(CAMPAIGN)
    run_chunk(load_campaign(path), 0, 1)   # numba's disk cache warm for every process
    assert cli(["campaign", str(path), "--out", str(d / "whole"), "--chunk", "3"]) == 0
    return path, (d / "whole" / "samples.parquet").read_bytes()


# -- Dask: a lost worker, a lost scheduler ---------------------------------------------------

# the scheduler's HTTP server moves off 8787 when another process of this shared
# machine holds it, and says so
@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")
def test_a_dask_worker_killed_mid_chunk_is_survived(campaign, tmp_path):
    """A LocalCluster of two worker processes; one is SIGKILLed while the
    scheduler says it runs a chunk.  Its nanny restarts it, the scheduler runs
    the chunk again, and samples.parquet is the undisturbed run's, byte for
    byte."""
    distributed = pytest.importorskip("distributed")
    path, whole = campaign
    out = tmp_path / "dask"
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        scheduler = cluster.scheduler   # in this process: read its state, no second client

        def kill_one_running():
            end = time.monotonic() + TIMEOUT
            while time.monotonic() < end and not killed:
                if _chunks(out):   # a chunk is done: find a worker running another one
                    for ws in list(scheduler.workers.values()):
                        keys = [str(getattr(ts, "key", ts)) for ts in list(ws.processing)]
                        if any(k.startswith("spacearm-campaign-") for k in keys):
                            os.kill(ws.pid, signal.SIGKILL)
                            killed.append(ws.address)
                            return
                time.sleep(0.02)

        t = threading.Thread(target=kill_one_running, daemon=True)
        t.start()
        code = cli(["campaign", str(path), "--out", str(out), "--chunk", "1", "--backend",
                    "dask", "--scheduler", cluster.scheduler_address])
        t.join(5)
    assert killed, "no worker was seen running a chunk"
    assert code == 0
    assert (out / "samples.parquet").read_bytes() == whole


def test_a_lost_scheduler_is_one_line_and_resumes_bitwise(campaign, tmp_path, capsys):
    """The scheduler (a process of its own) is SIGKILLed while the campaign
    runs: one line naming it and how to resume, exit code 1, the finished
    chunks kept; --resume (here on the local backend) gives the undisturbed
    run's samples.parquet byte for byte."""
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    path, whole = campaign
    out = tmp_path / "lost"
    env = _env()
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                              "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                              str(tmp_path / "s.json")], env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    worker = None
    try:
        import json
        _poll(lambda: (tmp_path / "s.json").is_file() and (tmp_path / "s.json").stat().st_size,
              "scheduler file", proc=sched)
        address = json.loads((tmp_path / "s.json").read_text())["address"]
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                   "--nthreads", "1", "--no-dashboard", "--nworkers", "1"],
                                  env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

        def kill_scheduler():
            _poll(lambda: _chunks(out), "a finished chunk")
            sched.kill()

        t = threading.Thread(target=kill_scheduler, daemon=True)
        t.start()
        with dask.config.set({"distributed.comm.timeouts.connect": "5s"}):
            code = cli(["campaign", str(path), "--out", str(out), "--chunk", "1", "--backend",
                        "dask", "--scheduler", address])
        t.join(5)
    finally:
        for p in (worker, sched):
            if p is not None:
                p.kill()
                p.wait()
    err = capsys.readouterr().err
    assert code == 1, err
    assert len(err.strip().splitlines()) == 1
    line = one_line(err)
    assert "lost the scheduler" in line and "--resume" in line and "finished chunks" in line
    kept = _chunks(out)
    assert kept and not (out / "samples.parquet").exists()
    assert cli(["campaign", str(path), "--out", str(out), "--resume"]) == 0
    assert (out / "samples.parquet").read_bytes() == whole


# -- SIGKILL ------------------------------------------------------------------------------------

def test_sigkill_mid_chunk_then_resume_is_bitwise(campaign, tmp_path, capsys):
    """A campaign SIGKILLed while it runs its chunks, then a chunk file cut
    short under a final name (a copy or a disk that lost its tail) and a
    leftover temporary: --resume removes both, reruns their samples (never
    reading them) and gives the undisturbed run's bytes."""
    path, whole = campaign
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "spacearm", "campaign", str(path), "--out", str(out),
           "--chunk", "1"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    _poll(lambda: len(_chunks(out)) >= 2, "two finished chunks", proc=proc)
    proc.kill()
    proc.communicate(timeout=60)
    done = _chunks(out)
    assert 2 <= len(done) < 12 and not (out / "samples.parquet").exists()
    good = (out / "chunks" / done[0]).read_bytes()
    cut = out / "chunks" / "000000011-000000012.parquet"   # not done yet: made up, half a file
    assert cut.name not in done
    cut.write_bytes(good[:len(good) // 2])
    (out / "chunks" / ".tmp-000000010-000000011.parquet").write_bytes(good[:100])
    capsys.readouterr()
    assert cli(["campaign", str(path), "--out", str(out), "--resume"]) == 0
    assert f"{12 - len(done)} to run" in capsys.readouterr().out   # the cut chunk redone
    assert (out / "samples.parquet").read_bytes() == whole
    assert not (out / "chunks").exists() and not stages(out)


def test_a_final_assembly_killed_outright_resumes(campaign, tmp_path, monkeypatch, capsys):
    """Every chunk written, then the process killed while it assembles the
    results: the state a SIGKILL there leaves (all chunk files, a staging
    folder with a partial samples.parquet in DIR, the campaign not marked
    complete).  --resume runs nothing (no IndexError), removes the staging
    folder and writes the undisturbed run's bytes."""
    from spacearm.commands import campaign as command

    path, whole = campaign
    out = tmp_path / "assembly"

    def killed(out_dir, camp):
        stage = out_dir / ".spacearm-stage-k1ll3d"
        stage.mkdir()
        (stage / "samples.parquet").write_bytes(whole[:len(whole) // 3])
        raise KeyboardInterrupt   # the process goes no further

    monkeypatch.setattr(command, "_finish", killed)
    assert cli(["campaign", str(path), "--out", str(out), "--chunk", "4"]) == 130
    monkeypatch.undo()
    assert len(_chunks(out)) == 3 and stages(out)
    capsys.readouterr()
    assert cli(["campaign", str(path), "--out", str(out), "--resume"]) == 0
    printed = capsys.readouterr().out
    assert "0 to run" in printed and ".spacearm-stage-k1ll3d" in printed
    assert (out / "samples.parquet").read_bytes() == whole
    assert not stages(out)


# -- a full disk ------------------------------------------------------------------------------

class file_size_limit:
    """``RLIMIT_FSIZE`` (soft) of this process lowered to ``size`` bytes in the
    block: a write past it fails with EFBIG (the command ignores SIGXFSZ), as
    on a full disk."""

    def __init__(self, size: int):
        self.size = size

    def __enter__(self):
        self.old = resource.getrlimit(resource.RLIMIT_FSIZE)
        self.handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (self.size, self.old[1]))

    def __exit__(self, *exc):
        resource.setrlimit(resource.RLIMIT_FSIZE, self.old)
        signal.signal(signal.SIGXFSZ, self.handler)


def _disk_full_line(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    line = one_line(err)
    assert "file too large" in line or "no space left" in line, line
    return line


def test_a_full_disk_during_simulate(tmp_path, capsys):
    """timeseries.csv outgrows the room: one line, exit 1, no --out, no stage."""
    args = ["simulate", "--scenario", "paper-1khz", "--controller", "ctc"]
    assert cli(args + ["--t-final", "0.2", "--out", str(tmp_path / "warm")]) == 0
    capsys.readouterr()
    before = snapshot(tmp_path)
    with file_size_limit(200_000):   # the CSV of 5 s is about 1 MB
        code = cli(args + ["--t-final", "5", "--out", str(tmp_path / "out")])
    assert code == 1
    line = _disk_full_line(capsys)
    assert "nothing was written" in line
    assert snapshot(tmp_path) == before and not stages(tmp_path)


def test_a_full_disk_during_reproduce(tmp_path, capsys):
    """The figures do not fit: one line, exit 1, nothing in --out, no stage."""
    out = tmp_path / "results"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    before = snapshot(tmp_path)
    with file_size_limit(20_000):   # a figure is larger
        code = cli(["reproduce", "--no-cost", "--out", str(out)])
    assert code == 1
    _disk_full_line(capsys)
    assert snapshot(tmp_path) == before and not stages(tmp_path)


def test_a_full_disk_during_a_campaign_keeps_the_chunks(campaign, tmp_path, capsys):
    """The chunks fit, the report does not: one line, exit 1, no results, no
    stage, the chunks kept; --resume finishes with the undisturbed bytes."""
    path, whole = campaign
    out = tmp_path / "full"
    with file_size_limit(60_000):
        code = cli(["campaign", str(path), "--out", str(out), "--chunk", "4"])
    assert code == 1
    line = _disk_full_line(capsys)
    assert "finished chunks are kept" in line and "--resume" in line
    assert len(_chunks(out)) == 3 and not stages(out)
    assert not any((out / f).exists() for f in ("samples.parquet", "report.html"))
    assert cli(["campaign", str(path), "--out", str(out), "--resume"]) == 0
    assert (out / "samples.parquet").read_bytes() == whole


# -- not enough room ---------------------------------------------------------------------------

def test_the_csv_estimate_bounds_the_file(tmp_path):
    """The size estimate is an upper bound of the real file, and not a wild one."""
    from spacearm import disk

    assert cli(["simulate", "--scenario", "paper-1khz", "--t-final", "2", "--out",
                str(tmp_path / "o")]) == 0
    real = (tmp_path / "o" / "timeseries.csv").stat().st_size
    rows = sum(1 for _ in open(tmp_path / "o" / "timeseries.csv")) - 1
    assert real <= disk.csv_bytes(rows, 2) <= 2.5 * real


def test_not_enough_room_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    """A filesystem with less free space than the run's files need: refused
    with one line naming the size and the keys (exit 2, nothing written);
    --force runs it."""
    from spacearm import disk

    monkeypatch.setattr(disk, "free_bytes", lambda path: 3 * 1024 ** 2)
    args = ["simulate", "--scenario", "paper-1khz", "--t-final", "600", "--out",
            str(tmp_path / "o")]
    assert cli(args) == 2
    line = one_line(capsys.readouterr().err)
    assert "timeseries.csv" in line and "--force" in line and "--t-final" in line
    assert "free" in line and list(tmp_path.iterdir()) == []
    assert cli(args[:4] + ["0.5"] + args[5:] + ["--force"]) == 0


# -- read-only output ----------------------------------------------------------------------------

def test_an_output_directory_read_only_after_the_runs_is_left_as_it_was(tmp_path, capsys,
                                                                        monkeypatch):
    """--out turns read-only while the files are moved into it (the second
    move fails with EROFS): the first, which had replaced the user's file, is
    undone; one line, exit 1, --out as it was, no stage."""
    import spacearm.output as output

    out = tmp_path / "o"
    out.mkdir()
    (out / "error.png").write_bytes(b"the user's old figure")
    (out / "keep.txt").write_text("untouched")
    before = snapshot(tmp_path)
    real, calls = os.replace, []

    def replace(src, dst, *a, **k):
        if Path(dst).parent == out and not Path(dst).name.startswith("."):
            calls.append(dst)
            if len(calls) == 2:
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dst))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(output.os, "replace", replace)
    code = cli(["simulate", "--scenario", "paper-1khz", "--t-final", "0.2", "--out", str(out)])
    assert code == 1 and len(calls) >= 2   # the second failed; then the undo
    line = one_line(capsys.readouterr().err)
    assert "read-only" in line.lower() and "as it was" in line
    monkeypatch.undo()
    assert snapshot(tmp_path) == before and not stages(tmp_path)
