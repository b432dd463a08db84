"""Default gains that fit the robot (spacearm.controllers.defaults).

Every law on every packaged robot, on every base it is meant for, with a
set-point and a sine inside its limits, runs out of the box: its gains are
fitted from the robot, the step torque at t = 0 stays inside the efforts, and
the paper's scenarios keep the paper's numbers.  The runs are short (1 s) and
share their kernels (one per law and backend/base)."""

from __future__ import annotations

import numpy as np
import pytest

from spacearm.controllers import CONTROLLERS, defaults
from spacearm.models.robot import PACKAGED_BASES
from spacearm.scenarios import build_scenario, load_scenario, run

COMBOS = [(robot, base) for robot, bases in PACKAGED_BASES.items() for base in bases]
LAWS = ("ctc", "pd", "smc", "nsmctc")


def scenario(robot: str, base: str, trajectory: str, t_final: float = 1.0):
    return build_scenario({
        "scenario": {"name": "fit", "t_final": t_final, "dt": 1e-3, "sample_time": 1e-3,
                     "trajectory": trajectory, "start": "rest"},
        "robot": {"packaged": robot, "base": base, "gravity": [0.0, 0.0, 0.0]},
        "trajectory": {"setpoint": {"q_deg": 20.0},
                       "sine": {"offset_deg": 0.0, "amplitude_deg": 20.0, "period": 2.0}},
    }, f"<{robot} on {base}>")


@pytest.mark.parametrize("robot,base", COMBOS)
def test_every_law_runs_out_of_the_box(robot, base):
    from spacearm.simulation import sample_time

    for trajectory in ("setpoint", "sine"):
        sc = scenario(robot, base, trajectory)
        tmax = np.asarray(sc.actuator.tau_max, float)
        for law in LAWS:
            ctrl = sc.controller(law)
            fitted = sc.fitted(law)
            assert fitted is not None and fitted.law == law
            for key, value in fitted.gains.items():   # the fitted gains, not the paper's
                np.testing.assert_allclose(np.asarray(getattr(ctrl, key), float),
                                           np.asarray(value, float))
            # the sampled loop of the law's linear part is stable at 1 kHz
            assert sample_time.check_scenario(sc, law, ctrl, trajectory).stable, law
            r = run(sc, ctrl)
            assert r.success, (robot, base, trajectory, law, r.message,
                               sc.gains_note(law, ctrl))
            assert np.all(np.isfinite(r.q))
            if trajectory == "setpoint":
                # the step torque at t = 0 inside the efforts (half of them by the rule;
                # NSMCTC adds its bounded sliding terms, 1 % of the step's)
                assert np.all(np.abs(r.tau[0]) <= 0.55 * tmax), (law, r.tau[0], tmax)
                if law == "ctc":
                    # the exact model cancels the dynamics: the error follows the
                    # critically damped e(t) = e0 (1 + wn t) exp(-wn t) of the rule
                    wn, e0 = fitted.wn, r.q[0] - r.q_ref[0]
                    t = r.t[:, None]
                    exact = e0 * (1 + wn * t) * np.exp(-wn * t)
                    np.testing.assert_allclose(r.q - r.q_ref, exact, atol=1e-2 * np.abs(e0).max())
                    # whose peak rate |e0| wn / e (at t = 1/wn) is inside the velocity limits
                    vmax = np.asarray(sc.plant.tree.velocity)
                    assert np.all(np.abs(r.qd).max(axis=0) <= 1.03 * np.minimum(
                        defaults.VELOCITY_SHARE * vmax, np.abs(e0) * wn / np.e)), law


def test_the_rule_by_hand():
    """One joint of inertia 2 kg m^2, effort 10 N m, a 0.5 rad step: half the
    effort allows wn^2 * 2 * 0.5 = 5, wn = sqrt(5); under the 5 rad/s target."""
    M = np.array([[2.0]])
    f = defaults.fit(CONTROLLERS["ctc"], M, [0.5], [10.0], 1e-3)
    assert f.wn == pytest.approx(np.sqrt(5.0), rel=1e-6) and "efforts of joint 1" in f.bound_by
    assert f.gains["kp"][0] == pytest.approx(5.0, rel=1e-5)
    assert f.gains["kd"][0] == pytest.approx(2 * np.sqrt(5.0), rel=1e-5)
    pd = defaults.fit(CONTROLLERS["pd"], M, [0.5], [10.0], 1e-3)
    assert pd.gains["kp"][0] == pytest.approx(10.0, rel=1e-5)     # wn^2 m
    smc = defaults.fit(CONTROLLERS["smc"], M, [0.5], [np.inf], 1e-3)
    assert smc.wn == defaults.WN_TARGET and smc.bound_by == "the target bandwidth"
    assert smc.gains["A"][0] == pytest.approx(10.0) and smc.gains["lam"][0] == 5.0
    v = defaults.fit(CONTROLLERS["ctc"], M, [0.5], [np.inf], 1e-3, velocity=[0.5])
    assert v.wn == pytest.approx(np.e * 0.8 * 0.5 / 0.5) and "velocity limit" in v.bound_by
    slow = defaults.fit(CONTROLLERS["ctc"], M, [0.5], [np.inf], 0.1)   # a 10 Hz loop
    assert slow.wn == pytest.approx(max(defaults.WN_MIN, 0.05 / 0.1))
    # coupling: PD's fastest pole wn * lambda_max(M^-1 diag M) under 0.05 / Ts
    Mc = np.array([[1.0, 0.9], [0.9, 1.0]])
    rho = np.max(np.linalg.eigvals(np.linalg.solve(Mc, np.diag(np.diag(Mc)))).real)
    c = defaults.fit(CONTROLLERS["pd"], Mc, [0.1, 0.1], [np.inf, np.inf], 0.002)
    assert rho == pytest.approx(1 / (1 - 0.9))
    assert c.wn == pytest.approx(0.05 / (0.002 * rho)) and "sample time" in c.bound_by


def test_the_paper_keeps_its_numbers():
    """The paper's scenarios (no [robot] table) keep the paper's gains, and a
    [robot] file's [controllers.NAME] table keeps its keys (the class defaults for
    the rest); a law without a table is fitted."""
    sc = load_scenario("paper")
    assert sc.fitted("ctc") is None
    ctc = sc.controller("ctc")
    assert np.all(np.asarray([ctc.kp, ctc.kd]) == 12.5)
    assert "[controllers.ctc]" in sc.gains_note("ctc", ctc)
    servicer = load_scenario("servicer")
    c = servicer.controller("ctc")
    assert np.all(np.asarray(c.kp) == 25.0) and np.all(np.asarray(c.kd) == 10.0)  # given
    assert servicer.controller("pd").kp != CONTROLLERS["pd"].kp   # no table: fitted
    note = servicer.gains_note("pd", servicer.controller("pd"))
    assert "derived from servicer_7dof" in note and "wn = " in note


def test_a_failure_names_the_gains(tmp_path, capsys):
    """A run that leaves its safe region says which gains it used and where
    they came from."""
    from spacearm.cli import main

    f = tmp_path / "stiff.toml"
    f.write_text('[scenario]\nname = "stiff"\nt_final = 0.5\ndt = 0.001\nsample_time = 0.001\n'
                 'trajectory = "setpoint"\nstart = "rest"\n'
                 '[robot]\npackaged = "paper_2link"\nbase = "fixed"\ngravity = [0.0, 0.0, 0.0]\n'
                 '[trajectory.setpoint]\nq_deg = 20.0\n'
                 '[controllers.ctc]\nkp = 5e6\n')
    code = main(["simulate", "--scenario", str(f), "--controller", "ctc",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1
    assert f"kp = 5e+06: [controllers.ctc] of {f}" in err
    assert "kd = 12.5: the class defaults (the paper's 2-link numbers" in err
