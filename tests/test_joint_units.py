"""Units by joint type (issue 24, section 3): a prismatic joint reads in metres,
m/s and newtons everywhere (console, figures, messages, limits, the units of
timeseries.csv, campaign tables), set-points are given in SI per joint, and a
-deg value for a prismatic joint is a one-line error naming the option.

No packaged robot has a prismatic joint, so the robot is a 3-joint planar arm
written here: two revolute joints and a prismatic joint of [0, 0.4] m, 50 N,
0.5 m/s at its tip.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hostile import cli, one_line

from spacearm import plots, units
from spacearm.models.robot import Robot

SLIDER = """<?xml version="1.0"?>
<robot name="slider_arm">
  <link name="base"><inertial><mass value="50"/>
    <inertia ixx="5" ixy="0" ixz="0" iyy="5" iyz="0" izz="5"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="3"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.06"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.05 0 0"/><mass value="1"/>
    <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="40" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="2"/></joint>
  <joint name="slide" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.4 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.4" effort="50" velocity="0.5"/></joint>
</robot>
"""
SETPOINT = (0.3, 0.5, 0.05)   # rad, rad, m


@pytest.fixture(scope="module")
def urdf(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("slider") / "slider.urdf"
    path.write_text(SLIDER)
    return path


@pytest.fixture(scope="module")
def run(urdf, tmp_path_factory):
    """One CLI run: CTC to the set-point 0.3 rad, 0.5 rad, 0.05 m for 3 s."""
    out = tmp_path_factory.mktemp("run") / "out"
    capture = pytest.MonkeyPatch()
    import io
    import sys

    buf = io.StringIO()
    capture.setattr(sys, "stdout", buf)
    try:
        code = cli(["simulate", "--robot", str(urdf), "--setpoint",
                    ",".join(map(str, SETPOINT)), "--t-final", "3", "--out", str(out)])
    finally:
        capture.undo()
    with open(out / "timeseries.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], float)
    return SimpleNamespace(code=code, stdout=buf.getvalue(), out=out, header=rows[0],
                           col={n: data[:, i] for i, n in enumerate(rows[0])},
                           metrics=json.loads((out / "metrics.json").read_text()))


def test_the_helper_gives_each_joint_type_its_units(urdf):
    robot = Robot.from_urdf(urdf)
    assert units.joint_kinds(robot) == ("revolute", "revolute", "prismatic")
    u = units.joint_units(robot)
    assert [(x.position, x.rate, x.effort) for x in u] == [
        ("rad", "rad/s", "N m"), ("rad", "rad/s", "N m"), ("m", "m/s", "N")]
    assert units.shown("revolute") == (180 / math.pi, "deg")
    assert units.shown("prismatic", deg=True) == (1.0, "m")      # never degrees
    assert units.position(0.05, "prismatic") == "0.05 m"
    assert units.position(math.pi / 9, "revolute") == "20 deg"
    # the paper's arm (no tree types given): revolute
    assert units.joint_kinds(None, 2) == ("revolute", "revolute")


def test_a_set_point_in_metres_is_reached_in_metres(run):
    assert run.code == 0
    c = run.col
    assert run.header[:4] == ["t", "q1", "q2", "q3"] and "tau3" in run.header
    for j, target in enumerate(SETPOINT, start=1):
        assert np.all(c[f"q{j}_ref"] == target)
    # CTC with its fitted gains is critically damped: e(t) = e0 (1 + wn t) exp(-wn t)
    # for a step from rest, so after 3 s the slide sits at 0.05 m to a fraction of a mm
    assert c["q3"][0] == 0.0
    assert abs(c["q3"][-1] - 0.05) < 5e-4
    e = c["q3"] - 0.05
    i = np.argmin(np.abs(e + 0.05 / 2))    # about half-way there
    t = c["t"][i]
    wn = next(w for w in np.linspace(0.5, 20, 40000)
              if abs((1 + w * t) * math.exp(-w * t) - abs(e[i]) / 0.05) < 1e-4)
    model = -0.05 * (1 + wn * c["t"]) * np.exp(-wn * c["t"])
    assert np.max(np.abs(e - model)) < 0.02 * 0.05
    # the slide's velocity limit (0.5 m/s) is not approached: a step of 0.05 m
    assert np.max(np.abs(c["qd3"])) < 0.5


def test_the_console_and_the_metrics_give_metres_and_newtons(run):
    line = next(s for s in run.stdout.splitlines() if s.startswith("RMSE"))
    j1, j2, j3 = (part.strip() for part in line[4:].split("   ") if part.strip())
    assert j1.startswith("joint 1:") and "rad (" in j1 and j1.endswith("deg)")
    assert j3.startswith("joint 3:") and j3.endswith(" m") and "deg" not in j3 \
        and "rad" not in j3
    rmse3 = float(j3.split()[2])
    assert rmse3 == pytest.approx(run.metrics["rmse"][2], rel=1e-3)
    tu = run.metrics["timeseries_units"]
    assert list(tu) == run.header
    assert (tu["q1"], tu["qd1"], tu["tau1"]) == ("rad", "rad/s", "N m")
    assert (tu["q3"], tu["q3_ref"], tu["qd3"], tu["tau3"], tu["e3"], tu["s3"]) == (
        "m", "m", "m/s", "N", "m", "m/s")


def test_figures_label_each_joint_by_its_type(urdf):
    from spacearm.controllers import CTC
    from spacearm.simulation import simulate
    from spacearm.trajectories import SetPoint

    robot = Robot.from_urdf(urdf)
    r = simulate(robot, CTC(robot, kp=25.0, kd=10.0), SetPoint(q=SETPOINT), 0.05, 1e-3)
    tracking = [a.get_ylabel() for a in plots.plot_tracking(r).axes]
    assert tracking == ["q [deg]", "q [deg]", "q [m]"]
    assert [a.get_ylabel() for a in plots.plot_tracking(r, deg=False).axes] == [
        "q [rad]", "q [rad]", "q [m]"]
    assert [a.get_ylabel() for a in plots.plot_velocity(r).axes][2] == "q' [m/s]"
    assert [a.get_ylabel() for a in plots.plot_error(r).axes][2] == "e [m]"
    assert [a.get_ylabel() for a in plots.plot_torque(r).axes] == [
        "τ [N m]", "τ [N m]", "F [N]"]
    # the slide is drawn in metres, unscaled; the elbow in degrees
    fig = plots.plot_tracking(r)
    assert np.allclose(fig.axes[2].get_lines()[0].get_ydata(), r.q_ref[:, 2])
    assert np.allclose(fig.axes[1].get_lines()[0].get_ydata(), np.degrees(r.q_ref[:, 1]))


def test_failure_messages_give_the_joints_units(urdf):
    from spacearm.controllers import CTC
    from spacearm.simulation import Actuator, JointLimits, simulate
    from spacearm.trajectories import SetPoint

    robot = Robot.from_urdf(urdf)
    ctrl = CTC(robot, kp=25.0, kd=10.0)
    r = simulate(robot, ctrl, SetPoint(q=SETPOINT), 1.0, 1e-3,
                 limits=JointLimits(lower=(-3, -3, 0.0), upper=(3, 3, 0.02)))
    assert not r.success and r.joint == 2
    assert "joint 3 left its safe region [0, 0.02] m at t =" in r.message
    r = simulate(robot, ctrl, SetPoint(q=(0.0, 0.0, 0.05)), 0.1, 1e-3,
                 actuator=Actuator(tau_max=(40.0, 20.0, 0.01), on_limit="fail"))
    assert not r.success
    assert "joint 3 force command exceeded its limit 0.01 N at t =" in r.message
    # a start outside the region, in metres
    with pytest.raises(Exception, match=r"joint 3 starts outside its safe region "
                                         r"\[0.01, 0.4\] m \(q3 = 0 m"):
        simulate(robot, ctrl, SetPoint(q=SETPOINT), 0.1, 1e-3,
                 limits=JointLimits(lower=(-3, -3, 0.01), upper=(3, 3, 0.4)))


@pytest.mark.parametrize("argv, option", [
    (["--setpoint-deg", "20"], "--setpoint-deg"),
    (["--setpoint-deg", "20,10,3"], "--setpoint-deg"),
    (["--amplitude-deg", "5,5,5", "--period", "2"], "--amplitude-deg"),
    (["--offset-deg", "1,2,3"], "--offset-deg"),
])
def test_a_deg_value_for_a_prismatic_joint_is_refused(urdf, tmp_path, capsys, argv, option):
    out = tmp_path / "o"
    assert cli(["simulate", "--robot", str(urdf), *argv, "--out", str(out)]) == 2
    err = one_line(capsys.readouterr().err)
    assert err.startswith(f"spacearm simulate: error: {option}: joint 3 (slide) is prismatic")
    assert option.removesuffix("-deg") + " " in err    # the SI option to use instead
    assert not out.exists()


def test_si_and_deg_together_and_limits_in_metres(urdf, tmp_path, capsys):
    out = tmp_path / "o"
    assert cli(["simulate", "--robot", str(urdf), "--setpoint", "0.1", "--setpoint-deg",
                "3", "--out", str(out)]) == 2
    assert "--setpoint: not with --setpoint-deg" in capsys.readouterr().err
    assert cli(["simulate", "--robot", str(urdf), "--setpoint", "0.3,0.5,0.5",
                "--out", str(out)]) == 2
    err = one_line(capsys.readouterr().err)
    assert "--setpoint: the reference of joint 3 (slide) reaches 0.5 m" in err
    assert "outside its safe region [0 m, 0.4 m] ([limits] lower, upper" in err
    assert not out.exists()


def test_robot_info_prints_the_slides_limits_in_metres(urdf, capsys):
    assert cli(["robot", "info", str(urdf)]) == 0
    row = next(s for s in capsys.readouterr().out.splitlines() if s.strip().startswith("slide"))
    assert row.split() == ["slide", "prismatic", "0", "m", "0.4", "m", "50", "N", "0.5", "m/s"]


def test_scenario_files_take_si_keys_and_refuse_degrees_on_a_slide(urdf, tmp_path):
    import tomli_w

    from spacearm.scenarios import DegreesOnPrismatic, ScenarioError, build_scenario

    def doc(**traj):
        return {"scenario": {"trajectory": "setpoint", "t_final": 1.0},
                "robot": {"urdf": str(urdf)}, "trajectory": traj}

    sc = build_scenario(doc(), "f.toml")
    # defaults: the -deg defaults go to the revolute joints, the slide stays at 0 m
    q = sc.reference("setpoint").evaluate([0.0])[0][0]
    assert np.allclose(q, [math.radians(10), math.radians(10), 0.0])
    a = sc.reference("sine").evaluate([0.0, 0.5])[0]
    assert np.all(a[:, 2] == 0.0)
    assert sc.limits.upper[2] == 0.4 and sc.limits.lower[2] == 0.0   # the URDF's, in m
    sc = build_scenario(doc(setpoint={"q": list(SETPOINT)}), "f.toml")
    assert np.array_equal(sc.reference().evaluate([1.0])[0][0], SETPOINT)
    # the written scenario reads back to the same reference and limits
    path = tmp_path / "s.toml"
    path.write_bytes(tomli_w.dumps(sc.doc).encode())
    from spacearm.scenarios import load_scenario

    back = load_scenario(path)
    assert np.array_equal(back.reference().evaluate([1.0])[0][0], SETPOINT)
    assert back.limits == sc.limits
    with pytest.raises(DegreesOnPrismatic, match=r"f.toml: \[trajectory.setpoint\] q_deg: "
                                                 r"joint 3 \(slide\) is prismatic"):
        build_scenario(doc(setpoint={"q_deg": [10, 10, 2]}), "f.toml")
    with pytest.raises(ScenarioError, match=r"\[limits\] lower_deg: joint 3"):
        build_scenario({**doc(), "limits": {"lower_deg": [-10, -10, 0]}}, "f.toml")
    with pytest.raises(ScenarioError, match=r"\[trajectory.sine\] amplitude_deg, amplitude: "
                                            r"give one"):
        build_scenario(doc(sine={"amplitude_deg": 3, "amplitude": 0.1}), "f.toml")


def test_paper_scenario_documents_are_unchanged():
    """The paper's arm turns: its documents keep their degree keys only."""
    from spacearm.scenarios import load_scenario

    sc = load_scenario("paper")
    assert set(sc.doc["trajectory"]["setpoint"]) == {"q_deg"}
    assert set(sc.doc["trajectory"]["sine"]) == {"offset_deg", "amplitude_deg", "period",
                                                 "phase"}
    assert {"lower", "upper"}.isdisjoint(sc.doc["limits"])


def test_campaign_tables_give_per_joint_units_by_type(urdf):
    from spacearm.campaign.units import campaign_kinds, label, unit

    camp = SimpleNamespace(kind="tracking", scenario_source=str(urdf.parent / "c.toml"),
                           scenario_raw={"robot": {"urdf": str(urdf)}})
    kinds = campaign_kinds(camp)
    assert kinds == ("revolute", "revolute", "prismatic")
    assert [unit(c, kinds) for c in ("rmse_1", "rmse_3", "peak_torque_3", "effort_3",
                                     "iae_3", "actuator.tau_max_3", "sensor.noise_qd_3")] == [
        "rad", "m", "N", "N² s", "m s", "N", "m/s"]
    assert label("rmse_3", kinds) == "rmse_3 [m]"
    assert unit("rmse_3") == "rad"     # without the robot: a revolute joint's
    assert campaign_kinds(SimpleNamespace(kind="tracking", scenario_raw={})) is None


def test_a_start_in_metres(urdf):
    """``[scenario] initial_q`` (SI) starts the slide off zero; ``initial_q_deg``
    on the robot with a slide is refused like every degree key."""
    from spacearm.scenarios import DegreesOnPrismatic, ScenarioError, build_scenario
    from spacearm.scenarios import run as run_scenario

    doc = {"scenario": {"trajectory": "setpoint", "t_final": 0.01, "initial_q": [0, 0, 0.1]},
           "robot": {"urdf": str(urdf)}, "trajectory": {"setpoint": {"q": [0, 0, 0.1]}},
           "controllers": {"ctc": {"kp": 25.0, "kd": 10.0}}}
    sc = build_scenario(doc, "f.toml")
    r = run_scenario(sc, "ctc")
    assert r.q[0, 2] == pytest.approx(0.1, abs=1e-12) and r.success
    with pytest.raises(DegreesOnPrismatic, match=r"\[scenario\] initial_q_deg: joint 3"):
        build_scenario({**doc, "scenario": {"initial_q_deg": [0, 0, 5]}}, "f.toml")
    with pytest.raises(ScenarioError, match=r"initial_q\[2\]: expected inside the safe "
                                            r"region of joint 3 \(\[limits\] \[0, 0.4\] m\)"):
        build_scenario({**doc, "scenario": {"initial_q": [0, 0, 0.5]}}, "f.toml")


def test_si_set_points_on_the_papers_arm_are_radians(tmp_path):
    """On revolute joints --setpoint (rad) and --setpoint-deg are one reference:
    0.5 rad is 180 / pi * 0.5 = 28.64788975654116 deg."""
    refs = []
    for argv, out in ((["--setpoint", "0.5,-0.25"], tmp_path / "si"),
                      (["--setpoint-deg", "28.64788975654116,-14.32394487827058"],
                       tmp_path / "deg")):
        assert cli(["simulate", *argv, "--controller", "ctc", "--t-final", "0.05", "--out",
                    str(out)]) == 0
        with open(out / "timeseries.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        refs.append([float(rows[-1]["q1_ref"]), float(rows[-1]["q2_ref"])])
        tu = json.loads((out / "metrics.json").read_text())["timeseries_units"]
        assert (tu["q1"], tu["tau2"]) == ("rad", "N m")
    assert refs[0] == [0.5, -0.25]
    assert np.allclose(refs[1], refs[0], rtol=0, atol=1e-15)
