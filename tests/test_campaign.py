"""Monte Carlo campaigns: reproducibility (chunks, backends, resume), statistics
checked against hand computations and a known dependence, the mission kind.

The campaigns here are tiny (a few samples of 0.5-1 s at 1 kHz), so the file
runs in well under a minute once numba's cache is warm.
"""

from __future__ import annotations

import json
import math
import os
import signal
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hostile import cli, one_line

from spacearm.campaign import load_campaign, run_chunk, sampling, stats, store
from spacearm.output import Interrupted

TINY = """
[campaign]
name = "tiny"
scenario = "paper-1khz"
controllers = ["ctc", "smc"]
samples = 7
seed = 3

[vary]
"scenario.t_final"      = { dist = "fixed", value = 0.5 }
"plant.mass_scale"      = { dist = "uniform", low = [0.8, 0.8], high = [1.2, 1.3] }
"sensor.noise_q"        = { dist = "uniform", low = 0.0, high = 1e-3 }
"sensor.delay"          = { dist = "choice", values = [0, 1, 2] }
"disturbance.amplitude" = { dist = "normal", mean = 0.0, std = 0.5, low = -1.0, high = 1.0 }
"sensor.noise_qd"       = { dist = "lognormal", mu = -6.0, sigma = 1.0 }

[success]
rmse = { max = 0.02 }
"""


def write(path: Path, text: str = TINY) -> Path:
    path.write_text(text)
    return path


def assert_bitwise(a: pa.Table, b: pa.Table) -> None:
    """Same columns, same values, bit for bit (NaN included)."""
    assert a.schema.equals(b.schema)
    assert a.num_rows == b.num_rows
    for name in a.schema.names:
        x = a.column(name).to_numpy(zero_copy_only=False)
        y = b.column(name).to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            assert np.array_equal(x.view(np.int64), y.view(np.int64)), name
        else:
            assert list(x) == list(y), name


@pytest.fixture
def tiny(tmp_path):
    return write(tmp_path / "tiny.toml")


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


# -- sampling ------------------------------------------------------------------------------

def test_values_depend_only_on_seed_and_index(tiny):
    camp = load_campaign(tiny)
    first = [sampling.values(camp, i) for i in range(7)]
    backwards = [sampling.values(camp, i) for i in reversed(range(7))][::-1]
    assert first == backwards
    assert sampling.values(load_campaign(tiny, seed=4), 0) != first[0]
    # in range, per joint, the int key whole
    for v in first:
        assert 0.8 <= v["plant.mass_scale"][0] <= 1.2 and 0.8 <= v["plant.mass_scale"][1] <= 1.3
        assert v["sensor.delay"] in (0, 1, 2)
        assert -1.0 <= v["disturbance.amplitude"][0] <= 1.0
        assert v["sensor.noise_qd"][0] > 0


def test_adding_a_key_leaves_the_others_values(tmp_path, tiny):
    more = write(tmp_path / "more.toml", TINY.replace(
        "[success]", '"actuator.effectiveness" = { dist = "uniform", low = 0.7, high = 1.0 }\n'
                     "\n[success]"))
    a, b = load_campaign(tiny), load_campaign(more)
    for i in range(3):
        va, vb = sampling.values(a, i), sampling.values(b, i)
        assert all(va[k] == vb[k] for k in va)


def test_distributions_have_their_moments():
    """10 000 draws of each distribution against its known mean and spread."""
    from spacearm.campaign.spec import Param

    def draws(dist, **args):
        p = Param("k", dist, 1, False, {k: np.atleast_1d(np.asarray(v, float))
                                         for k, v in args.items()})
        return np.array([sampling.draw(p, 9, i) for i in range(10_000)])

    u = draws("uniform", low=2.0, high=4.0)
    assert abs(u.mean() - 3.0) < 0.03 and abs(u.var() - 4 / 12) < 0.02
    n = draws("normal", mean=1.0, std=2.0, low=-math.inf, high=math.inf)
    assert abs(n.mean() - 1.0) < 0.06 and abs(n.std() - 2.0) < 0.06
    t = draws("normal", mean=0.0, std=1.0, low=0.0, high=math.inf)   # half-normal
    assert t.min() >= 0 and abs(t.mean() - math.sqrt(2 / math.pi)) < 0.03
    ln = draws("lognormal", mu=0.0, sigma=0.5)
    assert abs(np.median(ln) - 1.0) < 0.03 and abs(ln.mean() - math.exp(0.125)) < 0.03


# -- reproducibility ---------------------------------------------------------------------

def test_chunks_give_the_same_rows_bitwise(tiny):
    camp = load_campaign(tiny)
    whole = run_chunk(camp, 0, 7)
    parts = pa.concat_tables([run_chunk(camp, a, b) for a, b in ((0, 2), (2, 3), (3, 7))])
    assert_bitwise(whole, parts)
    assert whole.num_rows == 14
    assert whole.column("controller").to_pylist()[:4] == ["ctc", "smc", "ctc", "smc"]
    assert {"plant.mass_scale_1", "plant.mass_scale_2", "sensor.delay", "rmse_1", "rmse_2",
            "peak_torque_2"} <= set(whole.schema.names)
    assert "scenario.t_final" not in whole.schema.names   # fixed: not a column


def test_batch_metrics_are_evaluates_per_run(tiny):
    """The campaign's metrics, computed over a chunk's batch at once, are
    evaluate()'s of each run on its own, bit for bit, whatever the batch
    (here: a run that failed early mixed with full ones, and each run alone);
    the RMSE and the peak torque also against numpy on the logs."""
    from spacearm.campaign.runner import tracking_metrics
    from spacearm.metrics import evaluate
    from spacearm.simulation import simulate_batch

    camp = load_campaign(tiny)
    scs = [sampling.build(camp, i) for i in range(4)]
    ref = scs[0].reference()
    results = simulate_batch([s.plant for s in scs], [s.controller("smc") for s in scs], ref,
                             0.5, scs[0].dt, sensor=[s.sensor for s in scs],
                             disturbance=[s.disturbance for s in scs])
    from spacearm.simulation.hardware import JointLimits

    q0 = results[0].q[0]    # a safe region the reference leaves: the run stops early
    short = simulate_batch(scs[0].plant, scs[0].controller("smc"), ref, 0.5, scs[0].dt,
                           limits=JointLimits(tuple(q0 - 0.01), tuple(q0 + 0.01)))[0]
    assert not short.success and 0 < short.t.size < results[0].t.size
    runs, sc4 = results + [short], scs + scs[:1]
    together = tracking_metrics(runs, sc4)
    alone = [tracking_metrics([r], [s])[0] for r, s in zip(runs, sc4)]
    for r, s, row, one in zip(runs, sc4, together, alone):
        m = evaluate(r, band=s.metrics["band"], hf_cutoff=s.metrics["hf_cutoff"])
        for key in ("rmse", "iae", "itae", "convergence_time", "effort", "chattering_tv",
                    "chattering_hf"):
            for j in range(2):
                want = math.nan if m[key][j] is None else m[key][j]
                assert np.array_equal(row[f"{key}_{j + 1}"], want, equal_nan=True), key
        for key, v in m["lyapunov"].items():
            assert np.array_equal(row[f"lyapunov_{key}"], math.nan if v is None else v,
                                  equal_nan=True), key
        assert np.array_equal(np.array(list(row.values())), np.array(list(one.values())),
                              equal_nan=True)
        rmse = np.sqrt(((r.q - r.q_ref) ** 2).sum(axis=0) / r.t.size)
        assert [row["rmse_1"], row["rmse_2"]] == pytest.approx(rmse, rel=1e-12)
        assert [row["peak_torque_1"], row["peak_torque_2"]] == list(np.abs(r.tau).max(axis=0))


def test_cli_local_chunk_sizes_and_dask_two_workers_bitwise(tiny):
    """The command with chunks of 1 and of 4, and on a two-worker Dask
    LocalCluster: the same samples.parquet, bit for bit."""
    run_chunk(load_campaign(tiny), 0, 1)   # warm numba's disk cache for the workers
    assert cli(["campaign", str(tiny), "--out", "a", "--chunk", "1"]) == 0
    assert cli(["campaign", str(tiny), "--out", "b", "--chunk", "4"]) == 0
    assert cli(["campaign", str(tiny), "--out", "d", "--chunk", "2", "--backend", "dask",
                "--workers", "2"]) == 0
    a = pq.read_table("a/samples.parquet")
    assert_bitwise(a, pq.read_table("b/samples.parquet"))
    assert_bitwise(a, pq.read_table("d/samples.parquet"))
    assert sorted(os.listdir("a")) == ["campaign.json", "campaign.toml", "report.html",
                                       "samples.parquet", "summary.json"]
    summary = json.loads(Path("a/summary.json").read_text())
    ctc = summary["controllers"]["ctc"]
    k = sum(1 for s, c in zip(a.column("success").to_pylist(),
                              a.column("controller").to_pylist()) if s and c == "ctc")
    assert ctc["successes"] == k and ctc["runs"] == 7
    assert ctc["wilson_95"] == pytest.approx(list(stats.wilson(k, 7)))
    assert set(ctc["quantiles"]["rmse_1"]) == {"q05", "q50", "q95", "defined"}
    assert "plant.mass_scale_2" in summary["parameters"]
    html = Path("a/report.html").read_text()
    assert html.count("data:image/png;base64,") >= 4 and "[vary]" in html


def _probe_dashboard(monkeypatch) -> list:
    """Replace DaskBackend._client by one that also GETs the scheduler's
    ``/status`` page (the dashboard's) while the cluster runs: [(HTTP status,
    dashboard link)]."""
    import urllib.error
    import urllib.request

    from spacearm.campaign.backends import DaskBackend

    seen, real = [], DaskBackend._client

    def client(self):
        c, cluster = real(self)
        port = cluster.scheduler.http_server.port
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=20) as r:
                code = r.status
        except urllib.error.HTTPError as exc:
            code = exc.code
        seen.append((code, self.link if self.dashboard else None))
        return c, cluster

    monkeypatch.setattr(DaskBackend, "_client", client)
    return seen


def test_dashboard_is_served_only_with_the_option(tiny, monkeypatch, capsys):
    """Without --dashboard the LocalCluster's scheduler serves no dashboard
    (/status: 404); with it, /status is the dashboard (200) and the command
    prints its link."""
    pytest.importorskip("bokeh")
    run_chunk(load_campaign(tiny), 0, 1)   # warm numba's disk cache for the worker
    seen = _probe_dashboard(monkeypatch)
    args = ["campaign", str(tiny), "--out", "off", "--samples", "2", "--backend", "dask",
            "--workers", "1"]
    assert cli(args) == 0
    assert "dashboard:" not in capsys.readouterr().out
    assert cli(args[:3] + ["on"] + args[4:] + ["--dashboard"]) == 0
    assert [code for code, _ in seen] == [404, 200]
    assert "dashboard: http://127.0.0.1:" in capsys.readouterr().out


def test_tls_scheduler_gives_the_local_bits(tiny, monkeypatch):
    """--scheduler tls://... joins a TLS LocalCluster with Dask's own security
    configuration (here the certificates of Security.temporary() in
    distributed.comm.tls.*) and gives the local backend's rows bit for bit."""
    pytest.importorskip("cryptography")
    import dask
    from distributed import LocalCluster
    from distributed.security import Security

    assert cli(["campaign", str(tiny), "--out", "local", "--samples", "3"]) == 0
    sec = Security.temporary()
    config = {"distributed.comm.tls.ca-file": sec.tls_ca_file,
              "distributed.comm.tls.client.cert": sec.tls_client_cert,
              "distributed.comm.tls.client.key": sec.tls_client_key,
              "distributed.comm.require-encryption": True}
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tls://",
                      host="127.0.0.1", security=sec, dashboard_address=None) as cluster, \
            dask.config.set(config):
        assert cluster.scheduler_address.startswith("tls://127.0.0.1:")
        assert cli(["campaign", str(tiny), "--out", "tls", "--samples", "3", "--backend",
                    "dask", "--scheduler", cluster.scheduler_address, "--chunk", "2"]) == 0
    assert_bitwise(pq.read_table("local/samples.parquet"), pq.read_table("tls/samples.parquet"))


def test_resume_after_an_interrupt_equals_an_uninterrupted_run(tiny, monkeypatch, capsys):
    assert cli(["campaign", str(tiny), "--out", "whole", "--chunk", "2"]) == 0
    real = store.write_chunk
    calls = []

    def crash_after_two(out, a, b, table):
        real(out, a, b, table)
        calls.append((a, b))
        if len(calls) == 2:
            raise Interrupted(signal.SIGINT)   # Ctrl-C just after the second chunk

    monkeypatch.setattr(store, "write_chunk", crash_after_two)
    capsys.readouterr()
    assert cli(["campaign", str(tiny), "--out", "cut", "--chunk", "2"]) == 130
    line = one_line(capsys.readouterr().err)
    assert "4 of 7 samples" in line and "--resume" in line and "--out cut" in line
    chunks = sorted(os.listdir("cut/chunks"))
    assert chunks == ["000000000-000000002.parquet", "000000002-000000004.parquet"]  # whole files
    assert not Path("cut/samples.parquet").exists()
    monkeypatch.setattr(store, "write_chunk", real)
    # resume with another chunk size: only samples 4..6 run
    assert cli(["campaign", str(tiny), "--out", "cut", "--chunk", "3", "--resume"]) == 0
    assert "3 to run" in capsys.readouterr().out
    assert_bitwise(pq.read_table("whole/samples.parquet"), pq.read_table("cut/samples.parquet"))
    assert not Path("cut/chunks").exists()
    assert cli(["campaign", str(tiny), "--out", "cut", "--resume"]) == 0   # complete: no-op
    assert "nothing to run" in capsys.readouterr().out


@pytest.mark.slow
def test_sigint_to_a_running_campaign_leaves_whole_chunks(tiny, tmp_path):
    """A real Ctrl-C (SIGINT to the process) while chunks run: exit 130, one
    line saying how to resume, only complete chunk files; the resumed run
    equals an uninterrupted one."""
    import subprocess
    import sys
    import time

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(__file__).parents[1] / "src"), os.environ.get("PYTHONPATH", "")])}
    long = write(tmp_path / "long.toml", TINY.replace("samples = 7", "samples = 40"))
    cmd = [sys.executable, "-m", "spacearm", "campaign", str(long), "--out", "cut",
           "--chunk", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if Path("cut/chunks").is_dir() and len(os.listdir("cut/chunks")) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    line = one_line(err)
    assert "--resume" in line
    for name in os.listdir("cut/chunks"):
        assert not name.startswith(".")
        pq.read_table(f"cut/chunks/{name}")   # each a complete parquet file
    assert subprocess.run(cmd + ["--resume"], env=env, capture_output=True).returncode == 0
    assert cli(["campaign", str(long), "--out", "whole", "--chunk", "8"]) == 0
    assert_bitwise(pq.read_table("whole/samples.parquet"), pq.read_table("cut/samples.parquet"))


def test_resume_refuses_another_campaign(tiny, tmp_path, capsys):
    assert cli(["campaign", str(tiny), "--out", "r"]) == 0
    Path("r/campaign.json").write_text(Path("r/campaign.json").read_text().replace(
        '"complete": true', '"complete": false'))
    write(tiny, TINY.replace("seed = 3", "seed = 5"))
    before = sorted(os.listdir("r"))
    capsys.readouterr()
    assert cli(["campaign", str(tiny), "--out", "r", "--resume"]) == 2
    assert "sha256" in one_line(capsys.readouterr().err)
    assert sorted(os.listdir("r")) == before


# -- statistics ---------------------------------------------------------------------------

def test_wilson_interval_against_the_hand_computation():
    """p = 8/10, z = 1.959964: centre (p + z^2/20) / (1 + z^2/10) = 0.71674,
    half-width z sqrt(p q / 10 + z^2 / 400) / (1 + z^2/10) = 0.22655:
    [0.4902, 0.9433] (also Newcombe 1998, Table I); 0/10: [0, 0.2775]."""
    lo, hi = stats.wilson(8, 10)
    assert lo == pytest.approx(0.49016, abs=5e-5) and hi == pytest.approx(0.94332, abs=5e-5)
    lo, hi = stats.wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.27753, abs=5e-5)
    lo, hi = stats.wilson(10, 10)
    assert hi == 1.0 and lo == pytest.approx(1 - 0.27753, abs=5e-5)
    assert all(math.isnan(v) for v in stats.wilson(0, 0))


def test_spearman_against_the_hand_computation():
    # ranks without ties: rho = 1 - 6 sum d^2 / (n (n^2 - 1)); d = (-1, 1, -1, 1, 0)
    assert stats.spearman([1, 2, 3, 4, 5], [2, 1, 4, 3, 5]) == pytest.approx(1 - 24 / 120)
    x = np.linspace(0.1, 3, 50)
    assert stats.spearman(x, np.exp(-x)) == pytest.approx(-1.0)   # any monotone map
    assert stats.spearman(x, np.ones_like(x)) is None


BIAS = """
[campaign]
name = "bias"
scenario = "paper-1khz"
controllers = ["ctc"]
samples = 12
seed = 1

[vary]
"scenario.t_final"      = { dist = "fixed", value = 1.0 }
"disturbance.amplitude" = { dist = "fixed", value = [0.0, 0.0] }
"disturbance.bias"      = { dist = "uniform", low = [0.0, 0.0], high = [2.0, 0.0] }
"sensor.noise_q"        = { dist = "uniform", low = 0.0, high = 1e-6 }

[success]
rmse = { max = [0.01, 1.0] }
"""


def test_a_known_dependence_is_recovered_by_the_rank_correlation(tmp_path):
    """CTC on its exact model turns a constant torque b on joint 1 into linear
    error dynamics e'' + Kd e' + Kp e = M^-1 b: the error (RMSE, IAE) grows
    with b, and b decides success against an RMSE bound.  The sensor noise
    (1e-6 rad) does not matter: its correlations are small."""
    path = write(tmp_path / "bias.toml", BIAS)
    assert cli(["campaign", str(path), "--out", "b"]) == 0
    s = json.loads(Path("b/summary.json").read_text())["parameters"]
    bias = s["disturbance.bias_1"]["ctc"]
    assert bias["rmse_1"] > 0.98 and bias["iae_1"] > 0.98
    assert bias["success"] < -0.5
    assert abs(s["sensor.noise_q_1"]["ctc"]["rmse_1"]) < 0.7
    assert s["disturbance.bias_2"]["ctc"]["rmse_1"] is None   # a constant: undefined


# -- the capture mission ------------------------------------------------------------------

CAPTURE = """
[campaign]
name = "grasp"
scenario = "capture"
controllers = ["ctc"]
samples = 4
seed = 2

[vary]
"debris.grasp_error" = { dist = "choice", values = [[0.0, 0.0], [0.1, 0.0]] }
"debris.mass"        = { dist = "uniform", low = 5.0, high = 15.0 }

[success]
settling_time_overall = { max = 16.0 }
"""


def test_capture_campaign_uses_the_missions_criteria(tmp_path):
    """A planner 10 cm off the grasp point misses it (the gripper takes 3 cm):
    the run fails at the capture; with perfect knowledge it captures and
    settles."""
    path = write(tmp_path / "grasp.toml", CAPTURE)
    camp = load_campaign(path)
    table = run_chunk(camp, 0, 4).to_pylist()
    errors = {row["debris.grasp_error_1"] for row in table}
    assert errors == {0.0, 0.1}, "seed 2 draws both choices"
    for row in table:
        if row["debris.grasp_error_1"] == 0.1:
            assert not row["success"] and row["status"] == "capture: missed the grasp point"
            assert row["capture_position_error"] == pytest.approx(0.1, abs=0.01)
        else:
            assert row["success"], row["message"]
            assert row["capture_position_error"] < 0.03
            assert row["settling_time_overall"] <= 16.0


# -- named variants of a controller (issue 21: the matched-bandwidth CTC) ------------------

def test_a_variant_runs_beside_its_controller_with_its_own_gains(tmp_path):
    from spacearm.campaign.spec import controller_of
    from spacearm.experiments.runs import matched_ctc_gains
    from spacearm.scenarios import load_scenario

    text = TINY.replace('controllers = ["ctc", "smc"]', 'controllers = ["ctc", "ctc-stiff"]') + (
        '\n[variants.ctc-stiff]\ncontroller = "ctc"\nkp = [2500.0, 2500.0]\nkd = [100.0, 100.0]\n')
    camp = load_campaign(str(write(tmp_path / "v.toml", text)))
    rows = run_chunk(camp, 0, 3)
    ctrl = rows.column("controller").to_pylist()
    assert ctrl == ["ctc", "ctc-stiff"] * 3
    rm = rows.column("rmse_1").to_numpy()
    assert np.all(rm[1::2] < 0.2 * rm[0::2])   # 200x stiffer: a much smaller error
    sc = sampling.build(camp, 0)
    assert controller_of(camp, sc, "ctc-stiff").kp == (2500.0, 2500.0)
    # the packaged robustness campaign: the CTC of NSMCTC's own linear gains
    rob = load_campaign("robustness")
    kp, kd = matched_ctc_gains(load_scenario("paper-1khz").controller("nsmctc"))
    assert rob.controllers == ("ctc", "ctc-matched", "smc", "nsmctc")
    assert rob.variants["ctc-matched"] == ("ctc", {"kp": kp, "kd": kd})


@pytest.mark.parametrize("table, culprit", [
    ('[variants.fast]\ncontroller = "warp"\n', "[variants] fast"),
    ('[variants.fast]\ncontroller = "ctc"\nkp = -1.0\n', "[variants] fast"),
    ('[variants.ctc]\ncontroller = "ctc"\n', "[variants] ctc"),
])
def test_a_bad_variant_is_refused_naming_it(tmp_path, capsys, table, culprit):
    text = TINY.replace('controllers = ["ctc", "smc"]', 'controllers = ["ctc", "fast"]') + (
        "\n" + table)
    path = write(tmp_path / "bad.toml", text)
    assert cli(["campaign", str(path), "--out", "o"]) == 2
    err = one_line(capsys.readouterr().err)
    assert str(path) in err and "[variants]" in err and culprit.split()[1] in err, err
