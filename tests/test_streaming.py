"""A run in windows (``simulate_windows``, ``spacearm simulate``): the same run
bit for bit as in one piece, the same CSV, the same metrics, in memory that
does not hold the run."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hostile import cli

from spacearm import FixedBaseArm, bandpower
from spacearm.commands import simulate as simulate_command
from spacearm.metrics import RunningMetrics, evaluate
from spacearm.scenarios import load_scenario
from spacearm.simulation import SimResult, simulate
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


EXACT = ("max_abs_error", "peak_torque", "convergence_time", "success", "message", "t_final",
         "band")
SUMS = ("rmse", "iae", "ise", "itae", "effort", "chattering_tv")
EXACT_LYAPUNOV = ("V0", "V_end", "V_max", "Vdot_nonpositive_share", "Vdot_end")


def close(got, want, rel, abs_=0.0):
    """Equal to ``rel`` relative or ``abs_`` (None on both sides alike)."""
    if want is None or got is None:
        return got is want
    if math.isnan(want) or math.isinf(want):
        return str(got) == str(want)
    return got == pytest.approx(want, rel=rel, abs=abs_)


# The chattering share to 1e-12 relative, or 1e-22 absolute: below shares of about
# 1e-10, numpy's FFT itself is off the exact share (a long-double FFT's) by up to
# 5e-12 relative (paper-1khz, SMC: 1.5e-12 of the power above 50 Hz), the chunked
# one by as much, and the two differ by up to 2e-23 absolute.
HF_ABS = 1e-22


def assert_same(got, want, where):
    """RunningMetrics' dictionary against evaluate()'s: the maxima, the
    convergence time and the Lyapunov counts and ends bit for bit; the sums,
    the mean V' and the chattering share to the rounding of their order."""
    assert got.keys() == want.keys(), where
    for key in EXACT:
        assert got[key] == want[key], (where, key)
    for key in SUMS:
        assert all(close(g, w, 1e-12) for g, w in zip(got[key], want[key], strict=True)), \
            (where, key, got[key], want[key])
    assert all(close(g, w, 1e-12, HF_ABS) for g, w in zip(got["chattering_hf"],
                                                          want["chattering_hf"], strict=True)), \
        (where, got["chattering_hf"], want["chattering_hf"])
    assert got["lyapunov"].keys() == want["lyapunov"].keys()
    for key in EXACT_LYAPUNOV:
        assert got["lyapunov"][key] == want["lyapunov"][key], (where, key)
    assert close(got["lyapunov"]["Vdot_mean"], want["lyapunov"]["Vdot_mean"], 1e-12), where


def windows_of(result: SimResult, sizes) -> list[SimResult]:
    """``result`` cut into consecutive windows of ``sizes`` samples (cycled)."""
    out, a, k = [], 0, 0
    while a < result.t.size:
        b = min(a + sizes[k % len(sizes)], result.t.size)
        out.append(dataclasses.replace(
            result, internals={n: v[a:b] for n, v in result.internals.items()},
            **{f: getattr(result, f)[a:b] for f in FIELDS}))
        a, k = b, k + 1
    return out


def streamed(parts, capacity, **kw) -> dict:
    with RunningMetrics(capacity, **kw) as acc:
        for w in parts:
            acc.add(w)
        return acc.metrics()


def test_running_metrics_equal_evaluate(setup):
    """Fed in windows (of 1, 2, 3 samples too), the metrics are evaluate()'s
    of the whole run (a noisy run: t's steps differ in their last bits, so V'
    is numpy's non-uniform gradient); and the RMSE against numpy."""
    sc, ctrl, ref, kw = setup
    whole = simulate(sc.plant, ctrl, ref, 1.5, sc.dt, **kw)
    want = evaluate(whole, band=2e-3, hf_cutoff=40.0)
    for window in (1, 2, 3, 7, 500, 5000):
        parts = simulate_windows(sc.plant, ctrl, ref, 1.5, sc.dt, window=window, **kw)
        got = streamed(parts, whole.t.size, band=2e-3, hf_cutoff=40.0)
        assert_same(got, want, window)
    e = whole.q - whole.q_ref
    assert got["rmse"] == pytest.approx(np.sqrt(np.mean(e ** 2, axis=0)), rel=1e-12)
    assert any(v is not None for v in want["convergence_time"])
    assert 0 < min(want["chattering_hf"]) and max(want["chattering_hf"]) < 1


ARM = FixedBaseArm()


def synthetic(t, seed=0, tau_scale=1.0, smooth=False) -> SimResult:
    """A SimResult of given times: a decaying error, a torque (white noise on
    a mean, or a smooth one with a little noise), a sliding variable for V."""
    rng = np.random.default_rng(seed)
    t = np.asarray(t, dtype=float)
    n = t.size
    e = np.column_stack([0.01 * np.exp(-t) * np.cos(3 * t), -0.02 * np.exp(-2 * t)])
    if smooth:
        tau = np.column_stack([10 + np.sin(2 * np.pi * 0.3 * t), np.cos(t)]) \
            + 1e-4 * rng.standard_normal((n, 2))
    else:
        tau = tau_scale * (rng.standard_normal((n, 2)) + [5.0, -1.0])
    s = np.column_stack([np.exp(-t), np.sin(5 * t)]) + 0.1 * rng.standard_normal((n, 2))
    internals = {}
    internals["s1"], internals["s2"] = s[:, 0].copy(), s[:, 1].copy()
    q_ref = np.column_stack([np.sin(t), np.cos(t)])
    return SimResult(t=t, q=q_ref + e, qd=np.zeros((n, 2)), tau=tau, q_ref=q_ref,
                     qd_ref=np.zeros((n, 2)), qdd_ref=np.zeros((n, 2)),
                     x=np.hstack([q_ref + e, np.zeros((n, 2))]), internals=internals,
                     success=True, message="completed", status=0,
                     controller_state=np.zeros(1), plant=ARM, sample_time=1e-3)


def uneven(n, seed=1):
    return np.concatenate([[0.0], np.cumsum(np.random.default_rng(seed).uniform(5e-4, 2e-3,
                                                                                n - 1))])


STEP = 2.0 ** -10   # a step exact in binary: t's steps all equal, numpy's uniform gradient
TIMES = {
    "uniform": STEP * np.arange(3000),
    "uneven": uneven(3001),
    "uniform-but-the-last": np.append(STEP * np.arange(2999), 2998 * STEP + 1.5 * STEP),
    "uniform-but-the-first": np.concatenate([[0.0], 0.5 * STEP + STEP * np.arange(2999)]),
    "arange": 1e-3 * np.arange(2000),       # as the simulator's: steps differ in last bits
    "offset": 7.25 + STEP * np.arange(1000),
}


@pytest.mark.parametrize("times", TIMES, ids=TIMES)
@pytest.mark.parametrize("sizes", [(1,), (2,), (3,), (1, 2, 3, 5, 8), (257,), (10 ** 6,)],
                         ids=["1", "2", "3", "mixed", "257", "whole"])
def test_running_metrics_of_synthetic_runs(times, sizes):
    """Uniform and uneven time steps (numpy's two gradients, and the
    switch between them at the last or first step), any window sizes."""
    r = synthetic(TIMES[times])
    want = evaluate(r, band=5e-3, hf_cutoff=60.0)
    assert_same(streamed(windows_of(r, sizes), r.t.size + 10, band=5e-3, hf_cutoff=60.0),
                want, (times, sizes))


@pytest.mark.parametrize("N", [1, 2, 3, 4, 5, 6, 7, 9])
def test_running_metrics_of_short_runs(N):
    """Fewer than 3 samples (V' = 0), fewer than 4 (no spectrum), just above."""
    for t in (STEP * np.arange(N), uneven(N, seed=N)):
        r = synthetic(t, seed=N)
        want = evaluate(r, band=5e-3, hf_cutoff=60.0)
        for sizes in ((1,), (2,), (N,)):
            assert_same(streamed(windows_of(r, sizes), N, band=5e-3, hf_cutoff=60.0), want,
                        (N, sizes))


def test_running_lyapunov_with_undefined_values():
    """NaN in the sliding variable (V NaN, its neighbours' V' NaN) and an
    infinite V: the counts, V_max and the None entries are evaluate()'s."""
    r = synthetic(uneven(400))
    r.internals["s1"][[0, 50, 51, 199]] = np.nan
    want = evaluate(r)
    for sizes in ((1,), (3,), (50,)):
        assert_same(streamed(windows_of(r, sizes), 400), want, sizes)
    assert want["lyapunov"]["V0"] is None
    r.internals["s2"][300] = np.inf
    want = evaluate(r)
    assert want["lyapunov"]["V_max"] is None and want["lyapunov"]["Vdot_mean"] is None
    for sizes in ((1,), (3,), (50,)):
        assert_same(streamed(windows_of(r, sizes), 400), want, sizes)
    r.internals["s1"][:] = np.nan
    want = evaluate(r)
    assert all(v is None for v in want["lyapunov"].values())
    assert_same(streamed(windows_of(r, (7,)), 400), want, "all NaN")


@pytest.mark.parametrize("cutoff", [0.01, 3.0, 60.0, 240.0, 333.0, 400.0, 499.0, 499.99, 500.0,
                                    1e6])
@pytest.mark.parametrize("chunk", [1, 50, 1000, None])
def test_chattering_in_chunks(monkeypatch, cutoff, chunk):
    """The spectrum read back in chunks (of 1 sample to the whole), for
    cut-offs from nearly 0 to above the Nyquist frequency (500 Hz): the low
    band summed (cut-offs below about a quarter of the sampling rate), the
    high band summed (above), none (above Nyquist)."""
    if chunk is not None:
        monkeypatch.setattr(bandpower, "CHUNK", chunk)
    for N in (2001, 2000, 1999):   # m = 2000 (even: a Nyquist bin), 1944, 1920
        r = synthetic(1e-3 * np.arange(N), seed=N)
        want = evaluate(r, hf_cutoff=cutoff)
        got = streamed(windows_of(r, (333,)), N, hf_cutoff=cutoff)
        assert_same(got, want, (N, cutoff, chunk))
        if cutoff >= 500.0:
            assert got["chattering_hf"] == [0.0, 0.0]


def test_chattering_of_a_smooth_torque():
    """A smooth torque on a large mean with a little noise: high-band shares
    of 1e-7 .. 1e-10, where a share taken as the total less the low band
    would keep nothing."""
    for N, cutoff in ((30001, 1.0), (30001, 50.0), (30001, 200.0), (200001, 50.0)):
        r = synthetic(1e-3 * np.arange(N), smooth=True)
        want = evaluate(r, hf_cutoff=cutoff)
        assert 1e-11 < min(want["chattering_hf"]) < 1e-6
        assert_same(streamed(windows_of(r, (50_000,)), N, hf_cutoff=cutoff), want, N)


def test_running_metrics_of_the_paper_run():
    """``spacearm simulate``'s default: the paper's CTC at 0.1 ms, 10 s in
    windows of 50 000 samples (numpy's non-uniform gradient; power above 50
    Hz: 3e-12 and 2e-8 of the torques')."""
    from spacearm.scenarios import run_windows

    sc = load_scenario("paper")
    whole = simulate(sc.plant, sc.controller("ctc"), sc.reference(), 10.0, sc.dt,
                     disturbance=sc.disturbance, sensor=sc.sensor, actuator=sc.actuator,
                     limits=sc.limits, bound=sc.bound, log_every=sc.log_every,
                     x0=sc.initial_state(sc.reference()))
    want = evaluate(whole, band=sc.metrics["band"], hf_cutoff=sc.metrics["hf_cutoff"])
    assert 1e-12 < min(want["chattering_hf"]) < 1e-11
    parts = run_windows(sc, sc.controller("ctc"), trajectory=sc.trajectory, t_final=10.0,
                        window=50_000)
    assert_same(streamed(parts, whole.t.size, band=sc.metrics["band"],
                         hf_cutoff=sc.metrics["hf_cutoff"]), want, "paper")


@pytest.mark.parametrize("scale", [1e150, 1e200])
def test_running_metrics_of_a_diverging_run(scale):
    """Torques and V near overflow (a run diverging towards its 1e300 bound):
    the inf and NaN entries are evaluate()'s (no exception on the way)."""
    r = synthetic(uneven(300), tau_scale=scale)
    for name in ("s1", "s2"):
        r.internals[name][150:] *= scale
    with np.errstate(all="ignore"):
        want = evaluate(r)
        for sizes in ((1,), (7,), (300,)):
            assert_same(streamed(windows_of(r, sizes), 300), want, (scale, sizes))


def test_running_metrics_of_a_constant_torque():
    """No power after the mean is removed: 0, as evaluate() gives."""
    r = synthetic(STEP * np.arange(500))
    r = dataclasses.replace(r, tau=np.zeros((500, 2)))
    assert evaluate(r)["chattering_hf"] == [0.0, 0.0]
    assert streamed(windows_of(r, (7,)), 500)["chattering_hf"] == [0.0, 0.0]
    r = dataclasses.replace(r, tau=np.full((500, 2), 4.0))
    got = streamed(windows_of(r, (7,)), 500)["chattering_hf"]
    assert got == pytest.approx(evaluate(r)["chattering_hf"], abs=1e-25)


def test_running_metrics_refuse_more_than_announced_and_after_close():
    r = synthetic(STEP * np.arange(100))
    acc = RunningMetrics(99)
    with pytest.raises(ValueError, match="more than the 99"):
        acc.add(r)
    acc = RunningMetrics(100)
    acc.add(r)
    assert acc.metrics() == acc.metrics()       # mid-run and again: the file is kept
    acc.close()
    with pytest.raises(ValueError, match="closed"):
        acc.metrics()


def test_running_metrics_of_a_failing_run(setup):
    """A run that fails in its 4th window: fewer samples than announced (the
    spectrum's FFT length is that of the samples logged), evaluate()'s."""
    sc, ctrl, ref, kw = setup
    q0 = ref.evaluate([0.0])[0][0]
    kw = {**kw, "limits": JointLimits(tuple(q0 - 0.3), tuple(q0 + 0.3))}
    whole = simulate(sc.plant, ctrl, ref, 3.0, sc.dt, **kw)
    assert not whole.success
    want = evaluate(whole)
    for window in (3, 200):
        parts = simulate_windows(sc.plant, ctrl, ref, 3.0, sc.dt, window=window, **kw)
        got = streamed(parts, 3001)
        assert_same(got, want, window)
        assert not got["success"] and got["message"] == whole.message


def test_running_metrics_memory_is_flat():
    """What RunningMetrics holds and what its spectrum takes at the end
    (tracemalloc): within budget.spectrum_memory, the same for 10 and 40 s
    of 0.1 ms samples (but for the spectrum's bins, 16 B per joint)."""
    import tracemalloc

    from spacearm import budget

    peaks = []
    for seconds in (10, 40):
        N = seconds * 10_000 + 1
        full = synthetic(1e-4 * np.arange(N))
        parts = windows_of(full, (50_000,))
        del full
        tracemalloc.start()
        acc = RunningMetrics(N)
        for w in parts:
            acc.add(w)
        held = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        got = acc.metrics()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        acc.close()
        assert 0 < min(got["chattering_hf"])
        assert held < 1e5, held     # counts and sums; the torque is in the file
        assert peak < budget.spectrum_memory(2, 50 * seconds + 1), (seconds, peak)
        peaks.append(peak)
    assert peaks[1] - peaks[0] < 1e6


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
    assert_same({k: got[k] for k in want}, want, "command")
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
    """The estimate of a streamed run: one window's logs, the figures' copy
    and the spectrum's workspace; flat in the run length but for the
    spectrum's bins (while the run held whole grows tenfold)."""
    from spacearm import budget

    def streamed(t, cutoff=50.0):
        return budget.streamed_cost(t, 1e-4, 1e-4, 1, 2, simulate_command.WINDOW,
                                    simulate_command.PLOT_POINTS, hf_cutoff=cutoff).memory

    def whole(t):
        return budget.run_cost(t, 1e-4, 1e-4, 1).memory

    assert whole(100) / whole(10) == pytest.approx(10, rel=1e-3)
    assert streamed(100) / streamed(10) < 1.05
    assert streamed(10) < whole(10)
    assert streamed(3600) < min(2.5 * streamed(10), whole(3600) / 100)  # 112 MiB: 180 001 bins
    assert streamed(3600, cutoff=1e9) > budget.DEFAULT_MAX_MEMORY   # a quarter of the samples


def test_simulate_checks_memory_but_does_not_hold_the_run(tmp_path, capsys):
    """An hour at 0.1 ms: refused for its RK4 steps, not for its memory
    (about 0.1 GiB of the estimate, flat); a small --max-memory still refuses
    it, before any run, nothing written."""
    out = tmp_path / "o"
    assert cli(["simulate", "--scenario", "paper", "--t-final", "3600", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-steps" in err[0] and "--max-memory" not in err[0]
    assert cli(["simulate", "--scenario", "paper", "--t-final", "3600", "--max-steps", "1e12",
                "--max-memory", "32M", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-memory" in err[0] and "--t-final" in err[0]
    assert not out.exists()
