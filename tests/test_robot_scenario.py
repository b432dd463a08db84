"""Scenarios with a [robot] table: any URDF arm through the scenario format and
the command line, per-joint values of its length, the URDF's limits."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from spacearm.models.robot import Robot, packaged_robots
from spacearm.scenarios import SCENARIOS, build_scenario, load_document, load_scenario, run
from spacearm.scenarios.schema import ScenarioError

PAPER_URDF = packaged_robots()["paper_2link"]


def _paper_as_robot(name: str) -> dict:
    """A packaged two-link scenario with its [arm] replaced by the paper's
    URDF (the same links; gravity -9.8 along y)."""
    _, raw = load_document(name)
    raw.pop("arm")
    raw.pop("base", None)
    raw["plant"].pop("model", None)
    raw["robot"] = {"packaged": "paper_2link", "gravity": [0.0, -9.8, 0.0]}
    return raw


@pytest.mark.parametrize("controller", ["ctc", "nsmctc"])
def test_the_paper_scenario_through_a_robot_table_is_the_closed_form_run(controller):
    """[robot] packaged = "paper_2link" with paper-uncertain's other tables (a
    30 % heavier link 2 through [plant] mass_scale, the disturbance, the
    gains) runs the tree path; every sample equals the closed-form run."""
    closed = run("paper-uncertain", controller, t_final=1.0)
    sc = build_scenario(_paper_as_robot("paper-uncertain"), str(SCENARIOS["paper-uncertain"]))
    assert isinstance(sc.plant, Robot) and isinstance(sc.model, Robot)
    tree = run(sc, controller, t_final=1.0)
    assert tree.success and closed.success
    for a, b in ((tree.q, closed.q), (tree.qd, closed.qd), (tree.tau, closed.tau)):
        assert np.max(np.abs(a - b)) <= 1e-9 * max(1.0, np.max(np.abs(b)))


def test_mass_and_inertia_scales_act_on_the_bodies_of_the_joints():
    """scaled(s) with one s for every joint multiplies every inertial
    parameter of the arm by s, so M(q) and G(q) scale by s (both are linear in
    the inertial parameters); a scale on joint 2 alone equals the URDF with
    link 2's mass and inertia edited by hand."""
    base = Robot.packaged("planar_3link", base="fixed", gravity=(0.0, -9.81, 0.0))
    q = np.array([0.3, -0.7, 1.1])
    s = 1.7
    heavy = base.scaled(s)
    assert np.allclose(heavy.mass_matrix(q), s * base.mass_matrix(q), rtol=1e-13, atol=0)
    assert np.allclose(heavy.gravity_forces(q), s * base.gravity_forces(q), rtol=1e-13, atol=0)
    text = PAPER_URDF.read_text()
    edited = text.replace('<link name="link2">', '<link name="link2">', 1)
    two = Robot.from_urdf_string(text, gravity=(0.0, -9.8, 0.0))
    i = edited.index('<link name="link2">')
    j = edited.index('<mass value="1"/>', i)
    edited = edited[:j] + '<mass value="1.3"/>' + edited[j + len('<mass value="1"/>'):]
    by_hand = Robot.from_urdf_string(edited, gravity=(0.0, -9.8, 0.0))
    q2 = np.array([0.4, 0.9])
    assert np.allclose(two.scaled([1.0, 1.3]).mass_matrix(q2), by_hand.mass_matrix(q2),
                       rtol=1e-14, atol=1e-14)
    assert two.scaled([1.0, 1.3]).total_mass == pytest.approx(by_hand.total_mass, rel=1e-15)


def _robot_doc(tmp_path, robot: dict, **tables) -> tuple[dict, str]:
    raw = {"scenario": {"name": "r", "t_final": 0.5, "dt": 1e-3, "sample_time": 1e-3,
                        "trajectory": "setpoint"}, "robot": robot, **tables}
    return raw, str(tmp_path / "scenario.toml")


def test_per_joint_values_have_the_robots_length(tmp_path):
    raw, src = _robot_doc(tmp_path, {"packaged": "planar_3link", "base": "planar"},
                          plant={"mass_scale": [1.0, 1.1]})
    with pytest.raises(ScenarioError, match=r"\[plant\] mass_scale: expected 3 numbers"):
        build_scenario(raw, src)
    raw, src = _robot_doc(tmp_path, {"packaged": "planar_3link", "base": "planar"},
                          controllers={"ctc": {"kp": [1.0, 2.0, 3.0, 4.0]}})
    with pytest.raises(ScenarioError, match=r"\[controllers.ctc\] kp: expected 3 numbers"):
        build_scenario(raw, src)
    raw, src = _robot_doc(tmp_path, {"packaged": "planar_3link", "base": "planar"},
                          controllers={"ctc": {"kp": 30.0, "kd": [9.0, 10.0, 11.0]}})
    ctrl = build_scenario(raw, src).controller("ctc")
    assert tuple(ctrl.kp) == (30.0, 30.0, 30.0) and tuple(ctrl.kd) == (9.0, 10.0, 11.0)


@pytest.mark.parametrize("robot, tables, match", [
    ({"packaged": "planar_3link", "urdf": "x.urdf"}, {}, r"\[robot\]: expected exactly one"),
    ({"base": "free"}, {}, r"\[robot\]: expected exactly one"),
    ({"packaged": "nope"}, {}, r"\[robot\] packaged: robot: expected one of"),
    ({"urdf": "missing.urdf"}, {}, r"\[robot\] urdf: .*missing.urdf: cannot read"),
    ({"packaged": "planar_3link", "base": "orbit"}, {}, r"\[robot\] base: expected one of"),
    ({"packaged": "planar_3link"}, {"arm": {"m": 1.0}}, r"\[arm\]: not used with \[robot\]"),
    ({"packaged": "planar_3link"}, {"plant": {"model": "fixed"}}, r"\[plant\] model: not used"),
    ({"packaged": "planar_3link", "gravity": [0, 0]}, {}, r"\[robot\] gravity: expected 3"),
])
def test_a_bad_robot_table_names_the_file_and_key(tmp_path, robot, tables, match):
    raw, src = _robot_doc(tmp_path, robot, **tables)
    with pytest.raises(ScenarioError, match=match) as info:
        build_scenario(raw, src)
    assert str(info.value).startswith(src) and "\n" not in str(info.value)


def test_a_urdf_path_is_relative_to_the_scenario_and_its_limits_are_the_defaults(tmp_path):
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "three.urdf").write_text(
        packaged_robots()["planar_3link"].read_text())
    (tmp_path / "s.toml").write_text(
        '[scenario]\nname = "three"\ntrajectory = "setpoint"\n\n'
        '[robot]\nurdf = "arms/three.urdf"\nbase = "planar"\n\n'
        '[limits]\nupper_deg = [150, 160, 170]\n')
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.plant.n_joints == 3 and sc.plant.base == "planar"
    assert np.allclose(sc.limits.lower, -2.96705972839)          # the URDF's
    assert np.allclose(np.degrees(sc.limits.upper), [150, 160, 170])  # the file's
    assert np.allclose(sc.actuator.tau_max, 20.0)                 # the URDF's effort
    # the document travels: written out and loaded from elsewhere, it is the same
    again = build_scenario(tomllib.loads(sc.to_toml()), "/elsewhere/copy.toml")
    assert again.plant.n_joints == 3 and np.allclose(again.limits.upper, sc.limits.upper)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "spacearm", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_simulate_any_robot_from_the_command_line(tmp_path):
    """A three-link arm on a free-floating planar base, from its URDF, from
    rest at q = 0 to a per-joint set-point: CTC holding the exact GIM (the
    plant starts at zero momentum) leaves the linear error dynamics
    e'' + kd e' + kp e = 0, so the final error is the analytic one (to the
    zero-order hold's O(Ts)); the files hold three joints."""
    from scipy.linalg import expm

    from spacearm.controllers import CTC

    urdf = tmp_path / "three.urdf"
    urdf.write_text(packaged_robots()["planar_3link"].read_text())
    p = _cli("simulate", "--robot", str(urdf), "--base", "planar", "--setpoint-deg",
             "20,-10,15", "--t-final", "1", "--out", "out", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert len(m["rmse"]) == 3
    data = np.loadtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "out" / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "q1", "q2", "q3"] and "s3" in header
    assert header[-6:] == ["Px", "Py", "Pz", "Lx", "Ly", "Lz"]   # a planar base
    # the gains a --robot run fits to the robot (controllers.defaults), the same in Python
    from spacearm.controllers import defaults
    from spacearm.trajectories import SetPoint

    ctc = defaults.controller("ctc", Robot.from_urdf(urdf, "planar"),
                              SetPoint(q=tuple(np.radians([20.0, -10.0, 15.0]))), 1.0)
    assert isinstance(ctc, CTC)
    kp, kd = ctc.kp[0], ctc.kd[0]
    decay = expm(1.0 * np.array([[0.0, 1.0], [-kp, -kd]]))[0, 0]  # e(1) / e(0), e'(0) = 0
    target = np.array([20.0, -10.0, 15.0])
    e_final = np.degrees(data[-1, 1:4]) - target
    assert np.allclose(e_final, -target * decay, rtol=5e-3)
    assert 0.01 < decay < 0.2   # the test means something: the error is still visible
    bad = _cli("simulate", "--robot", "servicer_7dof", "--setpoint-deg", "1,2", "--out", "o2",
               cwd=tmp_path)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "[trajectory.setpoint] q_deg: expected 7 numbers" in bad.stderr
    assert not (tmp_path / "o2").exists()


def test_the_animation_draws_the_arm_of_its_kinematics(tmp_path):
    """The drawn link origins of the paper's arm are its closed-form forward
    kinematics (elbow and end effector from the mount); the GIF has the
    frames asked for, in 2-D for a planar arm and 3-D for a spatial one."""
    from PIL import Image

    from spacearm.animation import animate_run, link_points, robot_of
    from spacearm.models import ArmParams, FixedBaseArm

    arm = ArmParams(m=(1.0, 1.0), l=(1.0, 0.7), lc=(0.5, 0.35), I=(0.1, 0.05), g=9.8)
    robot = robot_of(FixedBaseArm(arm))
    q1, q2 = 0.4, -1.1
    origins, parents, _ = link_points(robot, np.array([q1, q2]))
    mount = origins[parents[parents >= 0][0]]  # the first joint's frame
    elbow = mount + [np.cos(q1), np.sin(q1), 0.0]
    ee = elbow + 0.7 * np.array([np.cos(q1 + q2), np.sin(q1 + q2), 0.0])
    assert any(np.allclose(o, elbow, atol=1e-12) for o in origins)
    assert any(np.allclose(o, ee, atol=1e-12) for o in origins)
    r = run("paper", "ctc", t_final=0.5)
    gif = animate_run(r, tmp_path / "a.gif", frames=7)
    assert Image.open(gif).n_frames == 7
    servicer = Robot.packaged("servicer_7dof", base="free")
    assert robot.is_planar and not servicer.is_planar


@pytest.mark.parametrize("controller, bound", [("ctc", 0.1), ("smc", 5e-3), ("nsmctc", 5e-3)])
def test_the_packaged_servicer_scenario_tracks_and_keeps_its_momentum(controller, bound):
    """The 7-DOF free flyer with 10 % heavier links than modelled and a joint
    disturbance: every law tracks, and since joint torques are internal the
    momentum of the true plant stays at its initial zero while the base recoils.
    CTC pays for the disturbance on the light wrist: its slow sine of 2e-3 N m
    on H*_77 = 1.2e-3 kg m^2 with kp = 25 leaves about T_d / (H*_77 kp) =
    0.067 rad; the sliding laws reject it."""
    sc = load_scenario("servicer")
    r = run(sc, controller, t_final=2.0)
    assert r.success, r.message
    err = np.max(np.abs(r.e[r.t > 1.0]))
    assert r.q.shape[1] == 7 and err < bound
    if controller == "ctc":
        assert err > 0.03   # the quasi-static error is there
    nq = sc.plant.nq
    P, L = sc.plant.momentum(r.x[-1, :nq], r.x[-1, nq:])
    assert np.max(np.abs(np.concatenate([P, L]))) < 1e-9
    assert np.max(np.abs(r.x[:, :3])) > 1e-4
