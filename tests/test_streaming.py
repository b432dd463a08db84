"""A run in windows (``simulate_windows``, ``spacearm simulate``): the same run
bit for bit as in one piece, the same CSV, the same metrics, in memory that
does not hold the run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hostile import cli

from spacearm.commands import simulate as simulate_command
from spacearm.metrics import RunningMetrics, evaluate
from spacearm.scenarios import load_scenario
from spacearm.simulation import simulate
from spacearm.simulation.hardware import JointLimits, Sensor
from spacearm.simulation.simulate import simulate_windows

FIELDS = ("t", "q", "qd", "tau", "q_ref", "qd_ref", "qdd_ref", "x")


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario("paper-1khz")
    # noise (numba's generator carried over), a delay line and NSMCTC's adapted
    # state: everything a window hands on to the next
    kw = dict(disturbance=sc.disturbance, sensor=Sensor(delay=3, seed=5, noise_q=1e-4,
                                                        noise_qd=1e-3),
              actuator=sc.actuator, limits=sc.limits)
    return sc, sc.controller("nsmctc"), sc.reference(), kw


def joined(parts, name):
    return np.concatenate([getattr(p, name) for p in parts])


@pytest.mark.parametrize("window, log_every", [(250, 1), (100, 3), (10_000, 2)])
def test_windows_are_the_run_bit_for_bit(setup, window, log_every):
    sc, ctrl, ref, kw = setup
    whole = simulate(sc.plant, ctrl, ref, 1.5, sc.dt, log_every=log_every, **kw)
    parts = list(simulate_windows(sc.plant, ctrl, ref, 1.5, sc.dt, window=window,
                                  log_every=log_every, **kw))
    assert len(parts) == math.ceil(1501 / (window // log_every * log_every))
    for f in FIELDS:
        assert np.array_equal(getattr(whole, f), joined(parts, f)), f
    for k, v in whole.internals.items():
        assert np.array_equal(v, np.concatenate([p.internals[k] for p in parts]),
                              equal_nan=True), k
    assert np.array_equal(whole.controller_state, parts[-1].controller_state)
    assert whole.success and all(p.success for p in parts)


def test_a_failing_run_ends_with_its_window(setup):
    sc, ctrl, ref, kw = setup
    q0 = ref.evaluate([0.0])[0][0]
    kw = {**kw, "limits": JointLimits(tuple(q0 - 0.3), tuple(q0 + 0.3))}
    whole = simulate(sc.plant, ctrl, ref, 3.0, sc.dt, **kw)
    assert not whole.success and 500 < whole.t.size < 3001
    parts = list(simulate_windows(sc.plant, ctrl, ref, 3.0, sc.dt, window=200, **kw))
    assert len(parts) == whole.t.size // 200 + 1
    assert all(p.success for p in parts[:-1]) and not parts[-1].success
    for f in FIELDS:
        assert np.array_equal(getattr(whole, f), joined(parts, f)), f
    last = parts[-1]
    assert (last.status, last.joint, last.message) == (whole.status, whole.joint, whole.message)
    assert last.t_fail == whole.t_fail


def test_running_metrics_equal_evaluate(setup):
    """Fed in windows, the metrics are evaluate()'s of the whole run: the
    maxima, the convergence time, the spectrum and the Lyapunov summary bit for
    bit; the sums to the rounding of their order; and the RMSE against numpy."""
    sc, ctrl, ref, kw = setup
    whole = simulate(sc.plant, ctrl, ref, 1.5, sc.dt, **kw)
    want = evaluate(whole, band=2e-3, hf_cutoff=40.0)
    for window in (1, 7, 500, 5000):
        acc = RunningMetrics(whole.t.size, band=2e-3, hf_cutoff=40.0)
        for w in simulate_windows(sc.plant, ctrl, ref, 1.5, sc.dt, window=window, **kw):
            acc.add(w)
        got = acc.metrics()
        for key in ("max_abs_error", "peak_torque", "convergence_time", "chattering_hf",
                    "lyapunov", "success", "message", "t_final", "band"):
            assert got[key] == want[key], (window, key)
        for key in ("rmse", "iae", "ise", "itae", "effort", "chattering_tv"):
            assert got[key] == pytest.approx(want[key], rel=1e-12, abs=0), (window, key)
    e = whole.q - whole.q_ref
    assert got["rmse"] == pytest.approx(np.sqrt(np.mean(e ** 2, axis=0)), rel=1e-12)
    assert any(v is not None for v in want["convergence_time"])


def test_the_command_streams_the_same_csv_and_metrics(tmp_path, monkeypatch):
    """``spacearm simulate`` in windows of 333 control samples (13 windows):
    the CSV is that of the run in one piece, byte for byte; the metrics are
    evaluate()'s of it; the figures come from a decimated copy."""
    monkeypatch.setattr(simulate_command, "WINDOW", 333)
    monkeypatch.setattr(simulate_command, "PLOT_POINTS", 1000)
    out = tmp_path / "out"
    assert cli(["simulate", "--scenario", "paper-1khz", "--controller", "smc", "--t-final",
                "4", "--out", str(out)]) == 0
    sc = load_scenario("paper-1khz")
    whole = simulate(sc.plant, sc.controller("smc"), sc.reference(), 4.0, sc.dt,
                     disturbance=sc.disturbance, sensor=sc.sensor, actuator=sc.actuator,
                     limits=sc.limits, bound=sc.bound, log_every=sc.log_every,
                     x0=sc.initial_state(sc.reference()))
    simulate_command.write_timeseries(tmp_path / "one.csv", whole)
    assert (out / "timeseries.csv").read_bytes() == (tmp_path / "one.csv").read_bytes()
    got = json.loads((out / "metrics.json").read_text())
    want = evaluate(whole, band=sc.metrics["band"], hf_cutoff=sc.metrics["hf_cutoff"])
    assert got["peak_torque"] == want["peak_torque"]
    assert got["lyapunov"] == want["lyapunov"]
    assert got["rmse"] == pytest.approx(want["rmse"], rel=1e-12)
    assert sorted(p.name for p in out.iterdir()) == sorted(simulate_command.FILES)


def test_decimated_copy_keeps_every_stride_and_the_last_sample(setup):
    sc, ctrl, ref, kw = setup
    whole = simulate(sc.plant, ctrl, ref, 1.0, sc.dt, **kw)
    kept = simulate_command.Decimated(7)
    for w in simulate_windows(sc.plant, ctrl, ref, 1.0, sc.dt, window=130, **kw):
        kept.add(w)
    r = kept.result()
    idx = np.r_[np.arange(0, whole.t.size, 7), whole.t.size - 1]
    for f in FIELDS:
        assert np.array_equal(getattr(r, f), getattr(whole, f)[idx]), f
    assert np.array_equal(r.internals["s1"], whole.internals["s1"][idx], equal_nan=True)


def test_budget_of_simulate_does_not_hold_the_run():
    """The estimate of a streamed run: one window's logs and the figures'
    copy, plus the kept series; ten times the run, far less than ten times
    the memory (while the run held whole grows tenfold)."""
    from spacearm import budget

    def streamed(t):
        return budget.streamed_cost(t, 1e-4, 1e-4, 1, 2, simulate_command.WINDOW,
                                    simulate_command.PLOT_POINTS).memory

    def whole(t):
        return budget.run_cost(t, 1e-4, 1e-4, 1).memory

    assert whole(100) / whole(10) == pytest.approx(10, rel=1e-3)
    assert streamed(100) / streamed(10) < 3.5
    assert streamed(3600) < whole(3600) / 4


def test_simulate_still_refuses_what_it_would_keep(tmp_path, capsys):
    """An hour at 0.1 ms keeps 3.6e7 samples of torque and V (2.1 GiB of the
    estimate): above the default limit, refused before any run, nothing written."""
    out = tmp_path / "o"
    assert cli(["simulate", "--scenario", "paper", "--t-final", "3600", "--max-steps", "1e12",
                "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-memory" in err[0] and "--t-final" in err[0]
    assert not out.exists()
