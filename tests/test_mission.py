"""The debris-capture mission: impact, planning, the default mission, errors, the CLI.

The default mission is flown twice at most (NSMCTC through the Python API,
and through ``spacearm mission`` for the outputs); everything else is
kinematics or a controller that is cheap to compile.  No wall-clock
assertions.
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from spacearm.cli import main
from spacearm.mission import (
    Debris,
    PlanningError,
    build_capture,
    fly,
    grasp,
    load_capture,
    mass_sweep,
)
from spacearm.mission import run as mission_run
from spacearm.mission.planning import eval_poly, hermite_quintic
from spacearm.models import FreeFloatingArm
from spacearm.scenarios import SCENARIOS, load_scenario
from spacearm.scenarios.schema import ScenarioError
from spacearm.validation import SpacearmError

CAPTURE_TOML = SCENARIOS["capture"]


def cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


def raw_capture() -> dict:
    return tomllib.loads(CAPTURE_TOML.read_text())


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@pytest.fixture(scope="module")
def scenario():
    return load_capture("capture")


@pytest.fixture(scope="module")
def plan(scenario):
    return scenario.plan()


# -- the impact ---------------------------------------------------------------------------

@pytest.mark.parametrize("trial", range(5))
def test_momentum_is_conserved_through_the_impact(trial, random_arm, random_base):
    rng = np.random.default_rng(1000 + trial)
    plant = FreeFloatingArm(random_arm(rng, g=0.0), random_base(rng))
    # any chaser state (its momentum need not be zero), any debris motion
    state = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 2),
                            rng.uniform(-0.3, 0.3, 3), rng.uniform(-1, 1, 2)])
    x, xd = state[:5], state[5:]
    ee = plant.frame_pose(x, "end_effector")[:2, 3]
    radius = rng.uniform(0.1, 0.6)
    u = rng.normal(size=2)
    u /= np.linalg.norm(u)
    t_c = 3.0
    debris = Debris(mass=rng.uniform(1, 50), radius=radius, inertia=rng.uniform(0.05, 5),
                    spin=rng.uniform(-1, 1), centre=tuple(ee + radius * u),
                    velocity=tuple(rng.uniform(-0.2, 0.2, 2)),
                    grasp_angle=math.atan2(-u[1], -u[0]), t_capture=t_c)
    imp = grasp(plant, state, debris, t_c)
    assert imp.position_error < 1e-12           # the grasp point was put at the end effector

    # before: chaser + debris, angular momentum about the inertial origin
    P_a, L_a = plant.momentum(x, xd)
    v_d = np.asarray(debris.velocity)
    c_d = debris.centre_at(t_c)
    p_before = P_a[:2] + debris.mass * v_d
    h_before = L_a[2] + debris.inertia * debris.spin + _cross(c_d, debris.mass * v_d)
    # after: the combined plant alone
    xp, xdp = imp.x_plus[:5], imp.x_plus[5:]
    np.testing.assert_array_equal(xp, x)            # positions do not jump
    P_c, L_c = imp.plant.momentum(xp, xdp)
    p_c, h_after = P_c[:2], L_c[2]
    scale_p = max(np.linalg.norm(p_before), 1e-300)
    assert np.linalg.norm(p_c - p_before) / scale_p < 1e-10
    assert abs(h_after - h_before) / abs(h_before) < 1e-10
    # an inelastic capture: kinetic energy cannot increase
    assert imp.energy_after <= imp.energy_before * (1 + 1e-12)
    # the combined mass matrix is the chaser's plus the debris rigidly in link 2
    point = (plant.two_link.arm.l[1] + imp.payload.offset[0], imp.payload.offset[1], 0.0)
    pos = (plant.frame_pose(x, "link2") @ [*point, 1.0])[:2]
    jv = plant.jacobian(x, "link2", point)[:2]
    np.testing.assert_allclose(pos, c_d, atol=1e-12)
    J = np.vstack([jv, [0, 0, 1, 1, 1]])
    D = np.diag([debris.mass, debris.mass, debris.inertia])
    np.testing.assert_allclose(imp.plant.mass_matrix(x), plant.mass_matrix(x) + J.T @ D @ J,
                               rtol=1e-12, atol=1e-12)
    # after the capture, debris and link 2 move as one body
    v_link = jv @ xdp
    w_link = xdp[2] + xdp[3] + xdp[4]
    p_check = imp.plant.mass_matrix(x)[:2] @ xdp
    assert np.all(np.isfinite(v_link)) and math.isfinite(w_link)
    np.testing.assert_allclose(p_check, p_before, rtol=1e-10, atol=1e-12)


def test_debris_grasp_point_kinematics():
    d = Debris(mass=10, radius=0.3, inertia=0.45, spin=0.4, centre=(2.0, 0.5),
               velocity=(-0.03, 0.02), grasp_angle=3.0, t_capture=9.0)
    t = np.array([3.0, 9.0, 12.0])
    h = 1e-5
    p, v, a = d.grasp_point(t)
    pp, vp, _ = d.grasp_point(t + h)
    pm, vm, _ = d.grasp_point(t - h)
    np.testing.assert_allclose((pp - pm) / (2 * h), v, atol=1e-8)
    np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(p - d.centre_at(t), axis=1), 0.3)
    np.testing.assert_allclose(d.centre_at(9.0), (2.0, 0.5))
    assert d.with_mass(20).inertia == pytest.approx(0.9)


def test_hermite_quintic_meets_its_boundary_conditions():
    c = hermite_quintic((0, 1), (0, 0), (0, 0), (2, -1), (0.3, 0.1), (-0.2, 0.05), 7.0)
    p, v, a = eval_poly(c, [0.0, 7.0])
    np.testing.assert_allclose(p, [[0, 1], [2, -1]], atol=1e-12)
    np.testing.assert_allclose(v, [[0, 0], [0.3, 0.1]], atol=1e-12)
    np.testing.assert_allclose(a, [[0, 0], [-0.2, 0.05]], atol=1e-12)


# -- planning -----------------------------------------------------------------------------

def test_planned_reference_meets_the_grasp_point(scenario, plan):
    model = scenario.model
    t_c = scenario.t_capture
    assert plan.t[-1] == pytest.approx(t_c)
    # the joint reference at t_c, with the base pose the zero-momentum motion gives
    x = np.concatenate([plan.base[-1], plan.q[-1]])
    ee = model.frame_pose(x, "end_effector")[:2, 3]
    v = model.generalized_jacobian(x, "end_effector")[:2] @ plan.qd[-1]
    g, vg, _ = scenario.debris.grasp_point(t_c)
    assert np.linalg.norm(ee - g) < 1e-4
    assert np.linalg.norm(v - vg) < 1e-4
    # the reference starts at rest at q0 and the simulator samples it exactly
    np.testing.assert_allclose(plan.q[0], scenario.q0)
    np.testing.assert_allclose(plan.qd[0], 0.0, atol=1e-9)
    q, qd, _ = plan.reference.evaluate(plan.t[[0, 100, -1]])
    np.testing.assert_allclose(q, plan.q[[0, 100, -1]])
    # the base pose really is what zero momentum implies: integrate it independently
    base = plan.base[0].copy()
    h = plan.t[1] - plan.t[0]
    for k in range(plan.t.size - 1):
        M = model.mass_matrix(np.concatenate([base, plan.q[k]]))
        bd = -np.linalg.solve(M[:3, :3], M[:3, 3:] @ plan.qd[k])
        base += h * bd
    np.testing.assert_allclose(base, plan.base[-1], atol=2e-3)


def test_unreachable_target_fails_before_any_simulation(monkeypatch):
    raw = raw_capture()
    raw["debris"]["centre"] = [4.0, 0.7]
    sc = build_capture(raw, "far.toml")

    def no_sim(*args, **kwargs):
        raise AssertionError("simulated despite an unplannable approach")

    monkeypatch.setattr(mission_run, "simulate", no_sim)
    monkeypatch.setattr(mission_run, "simulate_batch", no_sim)
    with pytest.raises(PlanningError, match="unreachable target"):
        mission_run.fly_all(sc, ["ctc"])
    assert issubclass(PlanningError, SpacearmError)


def test_reference_leaving_the_safe_region_fails_before_any_simulation(monkeypatch, plan):
    # the approach folds joint 2 from 120 deg to about 79 deg: forbid below 90
    raw = raw_capture()
    raw["limits"]["lower_deg"] = [-170.0, 90.0]
    sc = build_capture(raw, "narrow.toml")

    def no_sim(*args, **kwargs):
        raise AssertionError("simulated despite an unsafe reference")

    monkeypatch.setattr(mission_run, "simulate", no_sim)
    with pytest.raises(PlanningError, match=r"safe region of joint 2 .* at t = "):
        mission_run.fly(sc, "ctc")


def test_singular_approach_is_refused():
    raw = raw_capture()
    raw["debris"]["centre"] = [2.66, 0.67]     # the grasp point 1.97 m from the shoulder
    raw["approach"]["reach_margin"] = 0.0      # (reach 2 m): the arm nearly stretched
    sc = build_capture(raw, "edge.toml")
    with pytest.raises(PlanningError, match="singular configuration at t = .* deg"):
        sc.plan()


# -- the default mission ------------------------------------------------------------------

@pytest.fixture(scope="module")
def nsmctc_run(scenario, plan):
    return fly(scenario, "nsmctc", plan)


def test_nsmctc_meets_the_grasp_point_and_stays_safe(scenario, nsmctc_run):
    run = nsmctc_run
    assert run.success, run.message
    imp = run.impact
    assert imp is not None
    # at t_c, true states: within 1 cm and 1 cm/s of the grasp point
    assert imp.position_error < 0.01
    assert imp.velocity_error < 0.01
    x = run.approach.x[-1]
    g, vg, _ = scenario.debris.grasp_point(scenario.t_capture)
    assert np.linalg.norm(scenario.plant.frame_pose(x[:5], "end_effector")[:2, 3] - g) == \
        pytest.approx(imp.position_error)
    # every joint inside its safe region after the capture (and before)
    lo, hi = np.asarray(scenario.limits.lower), np.asarray(scenario.limits.upper)
    q_after = run.stow.q
    assert run.stow.t[0] == pytest.approx(scenario.t_capture)
    assert run.stow.t[-1] == pytest.approx(scenario.t_final)
    assert np.all(q_after > lo) and np.all(q_after < hi)
    assert min(run.metrics["after_capture"]["joint_limit_margin_deg"]) > 0
    # torques within the drive limits, stowed, the tumble stopped relative to the chaser
    assert np.all(np.abs(run.stow.tau) < np.asarray(scenario.actuator.tau_max))
    after = run.metrics["after_capture"]
    assert after["settling_time_overall_s"] is not None
    assert max(abs(v) for v in after["final_stow_error_deg"]) < 0.5
    assert abs(after["relative_spin_final_deg_s"]) < 0.5
    # the run is chained: the second phase starts from the post-impact state
    np.testing.assert_allclose(run.stow.x[0], imp.x_plus)
    # momentum through the impact and over the simulated stabilisation
    assert imp.linear_momentum_error < 1e-10 and imp.angular_momentum_error < 1e-10
    assert after["momentum_drift"]["angular"] < 1e-6


def test_torque_limit_fails_the_run_naming_time_and_joint(plan):
    raw = raw_capture()
    raw["actuator"]["tau_max"] = [3.0, 20.0]   # enough to approach, not to stop the debris
    sc = build_capture(raw, "weak.toml")
    run = fly(sc, "ctc", plan)
    assert not run.success
    assert run.phase == "stow"
    assert "joint 1 torque command exceeded its limit 3 N m at t = 9.0" in run.message
    assert run.stow.t[-1] < sc.t_final


def test_mass_sweep_runs_one_batch(plan):
    raw = raw_capture()
    raw["debris"]["mass_sweep"] = [5.0, 20.0]
    sc = build_capture(raw, "sweep.toml")
    run = fly(sc, "ctc", plan, sweep=False)
    rows = mass_sweep(sc, sc.controller("ctc"), run.approach, sc.mass_sweep)
    assert [r["debris_mass_kg"] for r in rows] == [5.0, 20.0]
    assert all(r["success"] for r in rows)
    assert all(r["angular_momentum_rel_error"] < 1e-10 for r in rows)
    # CTC does not know the debris: the heavier one is tracked worse
    assert max(rows[1]["max_abs_error_deg"]) > max(rows[0]["max_abs_error_deg"])


# -- scenario files -----------------------------------------------------------------------

def test_packaged_capture_scenarios_load():
    for name in ("capture", "capture-faults"):
        sc = load_capture(name)
        assert sc.doc["scenario"]["kind"] == "capture"
    faults = load_capture("capture-faults")
    assert faults.sensor.delay > 0 and max(faults.sensor.noise_q) > 0
    assert max(faults.actuator.effectiveness) < 1 and len(faults.mass_sweep) > 1
    default = load_capture("capture")
    assert default.sensor.delay == 0 and default.actuator.effectiveness == (1.0, 1.0)
    assert default.mass_sweep == ()


def test_kinds_do_not_mix():
    with pytest.raises(ScenarioError, match="capture scenario"):
        load_capture("paper")
    with pytest.raises(ScenarioError, match="kind"):
        load_scenario("capture")


def test_round_trip_of_the_scenario(tmp_path, scenario):
    path = tmp_path / "again.toml"
    path.write_text(scenario.to_toml("round trip"))
    again = load_capture(path)
    assert again.doc == {**scenario.doc, "scenario": {**scenario.doc["scenario"],
                                                      "name": scenario.name}}


# -- the CLI ------------------------------------------------------------------------------

def test_cli_bad_key_is_one_line_naming_file_and_key(tmp_path, capsys):
    text = CAPTURE_TOML.read_text().replace("radius = 0.3", "radius = 0.3\nradiuss = 0.4")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code = cli(["mission", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    assert str(path) in err and "radiuss" in err and "[debris]" in err
    assert not out.exists() or not any(out.iterdir())


def test_cli_bad_controller_and_unplannable_approach(tmp_path, capsys):
    assert cli(["mission", "capture", "--controller", "lqr", "--out",
                str(tmp_path / "a")]) == 2
    assert "--controller" in capsys.readouterr().err
    raw = CAPTURE_TOML.read_text().replace("centre = [2.2, 0.7]", "centre = [5.0, 0.7]")
    path = tmp_path / "far.toml"
    path.write_text(raw)
    assert cli(["mission", str(path), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unreachable target" in err
    assert not (tmp_path / "b" / "metrics.json").exists()


@pytest.fixture(scope="module")
def cli_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("mission")
    code = cli(["mission", "capture", "--out", str(out), "--controller", "nsmctc"])
    return code, out


def test_cli_writes_metrics_report_and_gif(cli_out):
    code, out = cli_out
    assert code == 0
    for name in ("metrics.json", "report.html", "capture.gif", "joints.png", "capture.png",
                 "torques.png", "base.png", "scenario.toml"):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())
    n = m["controllers"]["nsmctc"]
    assert n["success"] is True
    assert n["capture"]["position_error_m"] < 0.01
    assert n["capture"]["velocity_error_m_s"] < 0.01
    assert n["capture"]["angular_momentum_rel_error"] < 1e-10
    for key in ("rmse_deg", "settling_time_s", "peak_torque_Nm", "joint_limit_margin_deg"):
        assert key in n["after_capture"]
    assert "attitude_excursion_deg" in n["base"]
    assert min(n["joint_limit_margin_deg"]) > 0
    html = (out / "report.html").read_text()
    assert "data:image/gif;base64," in html and "data:image/png;base64," in html
    assert "<table" in html and "NSMCTC" in html and "not modelled" in html.lower()
    from PIL import Image

    gif = Image.open(out / "capture.gif")
    assert gif.n_frames == 100
    assert (out / "capture.gif").stat().st_size < 500_000
    # the scenario as run loads again
    assert load_capture(out / "scenario.toml").t_capture == 9.0
