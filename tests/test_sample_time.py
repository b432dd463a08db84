"""The sample-time check (simulation/sample_time.py) against the Jury
conditions worked by hand, against divergences it must predict, and the
commands' warnings; ``reproduce`` on every packaged tracking scenario."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hostile import cli, one_line, write_edited

from spacearm.controllers import CTC, NSMCTC, SMC
from spacearm.models import FixedBaseArm
from spacearm.scenarios import SCENARIOS, load_document, load_scenario
from spacearm.simulation import sample_time as st

Q = np.zeros((1, 2))


def _rho(ctrl, q=Q):
    return st.check(ctrl, ctrl.name, q).radius


@pytest.mark.parametrize("kp, kd, ts, stable", [
    (12.5, 12.5, 1e-3, True),
    (100.0, 1990.0, 1e-3, True),      # Kd Ts = 1.99 < 2
    (100.0, 2010.0, 1e-3, False),     # Kd Ts = 2.01 > 2
    (3000.0, 1.0, 1e-3, False),       # Kp Ts / 2 = 1.5 > Kd = 1
    (1000.0, 1.0, 1e-3, True),        # Kp Ts / 2 = 0.5 < Kd = 1
])
def test_ctc_follows_the_jury_conditions(kp, kd, ts, stable):
    """z^2 - (2 - Kd Ts - Kp Ts^2/2) z + 1 - Kd Ts + Kp Ts^2/2 is Schur stable
    iff Kp > 0, Kd Ts < 2 and Kp Ts / 2 < Kd (worked by hand, not by the code)."""
    by_hand = kp > 0 and kd * ts < 2 and kp * ts / 2 < kd
    assert by_hand == stable
    res = st.check(CTC(model=FixedBaseArm(), kp=kp, kd=kd, sample_time=ts), "ctc", Q)
    assert res.stable == stable
    roots = np.roots([1.0, -(2 - kd * ts - kp * ts * ts / 2), 1 - kd * ts + kp * ts * ts / 2])
    assert res.radius == pytest.approx(np.max(np.abs(roots)), rel=1e-9)


def test_a_delay_is_in_the_loop():
    """A stable CTC loop at 1 ms becomes unstable with enough sensor delay."""
    ctrl = CTC(model=FixedBaseArm(), kp=400.0, kd=300.0, sample_time=1e-3)
    assert st.check(ctrl, "ctc", Q).stable
    assert not st.check(ctrl, "ctc", Q, delay=5).stable


def test_the_sliding_slope_needs_lambda_ts_below_two():
    arm = FixedBaseArm()
    assert st.check(SMC(model=arm, lam=1900.0, A=0.0, alpha=0.0, sample_time=1e-3),
                    "smc", Q).stable
    assert not st.check(SMC(model=arm, lam=2100.0, A=0.0, alpha=0.0, sample_time=1e-3),
                        "smc", Q).stable


def test_nsmctc_at_one_kilohertz_needs_slope_max():
    """The paper's Lambda1/Lambda2 = 2000 1/s at Ts = 1 ms: predicted unstable,
    with the keys and the remedy named; bounded to 200 1/s (paper-1khz) or at
    0.1 ms (paper): stable."""
    arm = FixedBaseArm()
    bad = st.check(NSMCTC(model=arm, sample_time=1e-3), "nsmctc", Q)
    assert not bad.stable and bad.radius > 1.0
    msg = bad.message()
    assert "slope_max" in msg and "sample_time" in msg and "lam1" in msg and "NSMCTC" in msg
    assert st.check(NSMCTC(model=arm, sample_time=1e-3, slope_max=200.0), "nsmctc", Q).stable
    assert st.check(NSMCTC(model=arm, sample_time=1e-4), "nsmctc", Q).stable
    for name in ("paper", "paper-1khz", "paper-uncertain", "free-floating"):
        sc = load_scenario(name)
        assert all(st.check_scenario(sc, c).stable for c in ("ctc", "smc", "nsmctc")), name


def test_a_predicted_divergence_is_warned_and_named_when_it_happens(tmp_path, capsys):
    """simulate: a warning line naming the controller, keys and remedy; the run
    goes ahead and its divergence is said to be predicted (exit 1); --strict
    refuses it (exit 2, nothing written)."""
    path = write_edited(tmp_path / "ts.toml", lambda d: d["scenario"].update(sample_time=1e-3))
    args = ["simulate", "--scenario", str(path), "--controller", "nsmctc", "--out",
            str(tmp_path / "o")]
    assert cli(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2
    assert "warning" in err[0] and "NSMCTC" in err[0] and "slope_max" in err[0]
    assert "diverged" in err[1] and "the sample-time check predicted it" in err[1]
    assert cli(args[:-1] + [str(tmp_path / "s"), "--strict"]) == 2
    line = one_line(capsys.readouterr().err)
    assert "--strict" in line and "slope_max" in line and "sample_time" in line
    assert not (tmp_path / "s").exists()


def test_every_packaged_tracking_scenario_reproduces_or_is_refused(tmp_path, capsys):
    """reproduce on every packaged tracking scenario: paper and paper-uncertain
    (test_paper.py), free-floating and paper-1khz here (one run, one in each
    role), and a scenario it cannot judge (servicer's 7-joint robot) refused
    at load with one line.  No traceback; a failed run is exit 1 with one line
    per kind and the report saying so at the top; every sweep point the check
    predicts unstable diverged."""
    tracking = {name for name in SCENARIOS
                if load_document(name)[1]["scenario"].get("kind", "tracking") == "tracking"}
    refused = {name for name in tracking if "robot" in load_document(name)[1]}
    covered = {"paper", "paper-uncertain", "free-floating", "paper-1khz"}
    assert tracking == covered | refused, "a packaged scenario that no test reproduces"
    for name in sorted(refused):
        assert cli(["reproduce", "--scenario", name, "--out", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "two-link" in err
        assert not (tmp_path / name).exists()
    out = tmp_path / "r"
    code = cli(["reproduce", "--scenario", "free-floating", "--uncertain", "paper-1khz",
                "--no-cost", "--out", str(out)])
    err = capsys.readouterr().err
    assert "Traceback" not in err and code in (0, 1)
    doc = json.loads((out / "metrics.json").read_text())
    lines = [ln for ln in err.strip().splitlines() if ln]
    head = (out / "report.html").read_text().split("<table", 1)[0]
    # a run repeated under another reading of NSMCTC that fails is that reading's
    # result (issue 21): listed apart, not a failure of the reproduction
    from spacearm.experiments.runs import BASE_READING

    def other_reading(r):
        return r.get("reading") not in (None, BASE_READING)

    failed = [r for r in doc["runs"] if r["success"] is False and not other_reading(r)]
    for r in doc["runs"]:
        if r["success"] is False and other_reading(r):
            assert any(r["controller"] in ln
                       for ln in doc["failures"]["runs_under_other_readings"]), r
            assert r["controller"] in head
    assert (code == 1) == bool(failed) == ("Not everything could be judged" in head)
    assert len(lines) == sum(1 for k in ("runs", "figures", "claims") if doc["failures"][k])
    assert all(ln.startswith("spacearm reproduce: ") for ln in lines)
    for r in failed:   # each failed run is named on stderr and at the top of the report
        assert r["controller"] in lines[0] and r["controller"] in head
    # the 1 kHz scenarios cannot hold the paper's SMC slope of 2000 1/s: predicted
    assert any("SMC, slope 2000/s" in r["controller"] for r in failed)
    assert "the sample-time check predicted it" in lines[0]
    for row in doc["sample_time_sweep"]:
        assert "check" in row
        if row["predicted_stable"] is False:
            assert row["success"] is False, row
    assert math.isfinite(doc["runs"][0]["rmse"][0])


def test_a_log_too_sparse_for_the_metrics_is_refused_at_load(tmp_path, capsys):
    """log_every as long as the run: refused before any run, naming the keys
    (simulate and reproduce), nothing written."""
    path = write_edited(tmp_path / "sparse.toml",
                        lambda d: d["scenario"].update(log_every=100000))
    for argv in (["simulate", "--scenario", str(path)],
                 ["reproduce", "--no-cost", "--uncertain", str(path)]):
        assert cli(argv + ["--out", str(tmp_path / "o")]) == 2
        line = one_line(capsys.readouterr().err)
        assert "log_every" in line and "sparse.toml" in line and "logged samples" in line
        assert not (tmp_path / "o").exists()
