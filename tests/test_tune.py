"""Levenberg-Marquardt tuning: the held-out error is no larger than untuned."""

from __future__ import annotations

from spacearm.cli import main
from spacearm.experiments.tuning import tune_nsmctc
from spacearm.scenarios import load_scenario, run


def test_tuned_error_on_held_out_trajectory_is_no_larger():
    sc = load_scenario("paper-uncertain")
    res = tune_nsmctc(sc, train="sine", test="poly", t_final=5.0, max_nfev=8)
    assert res.cost_after <= res.cost_before
    for j in range(2):
        assert res.rmse_test_after[j] <= res.rmse_test_before[j]
    c = res.controller
    for name in ("kp", "kd", "lam1", "lam2"):
        lo, hi = getattr(c, f"{name}_box")
        assert all(lo <= v <= hi for v in getattr(c, name))


def test_tune_command_writes_a_scenario_that_simulate_accepts(tmp_path, capsys):
    out = tmp_path / "tuned.toml"
    # paper-uncertain runs at 0.1 ms: 3 + 5 Jacobians of 28 + 1 runs are 232 runs, so
    # 3e6 steps leave floor(3e6 / 232) = 12931 samples, 12930 control periods of 0.1 ms,
    # per run
    assert main(["tune", "paper-uncertain", "--max-nfev", "3", "--max-steps", "3e6",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "before" in text and "after" in text and "held-out" in text
    assert "(sine for 1.293 s, held-out poly)" in text
    sc = load_scenario(out)
    assert len(sc.controller("nsmctc").w0) == 20
    assert run(sc, "nsmctc", t_final=1.0).success
    assert main(["simulate", "--scenario", str(out), "--controller", "nsmctc", "--t-final", "1",
                 "--out", str(tmp_path / "sim")]) == 0


def test_tune_bad_arguments(tmp_path, capsys):
    assert main(["tune", "paper-uncertain", "--out", str(tmp_path / "x.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["tune", "paper-uncertain", "--train", "sine", "--test", "sine",
                 "--out", str(tmp_path / "t.toml")]) == 2
    assert not (tmp_path / "t.toml").exists()
