"""The first hour of a new user (issue 24): Gym's capture pointer and
collision status, controller names in any case, servicer_7dof's joint names,
the campaign's step-limit remedy, checks before the run, ``robot info``, one
start state.
"""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import tomli_w
from hostile import cli, one_line

import spacearm.envs  # noqa: F401  (registers the environments)
from spacearm.models.robot import Robot
from spacearm.scenarios import load_document


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


# -- Gym ------------------------------------------------------------------------------------

def test_tracking_on_a_capture_scenario_points_to_capture_v0():
    with pytest.raises(ValueError, match=r"spacearm/Capture-v0.*scenario='capture'"):
        gym.make("spacearm/Tracking-v0", scenario="capture")


def test_an_episode_ended_by_a_collision_says_so(tmp_path):
    """A debris disc of 5 m covers the arm: the first step touches it."""
    _, raw = load_document("capture")
    raw["debris"]["radius"] = 5.0
    path = tmp_path / "big.toml"
    path.write_bytes(tomli_w.dumps(raw).encode())
    env = gym.make("spacearm/Capture-v0", scenario=str(path)).unwrapped
    env.reset(seed=0)
    _, r, term, _, info = env.step(np.zeros(env.action_space.shape))
    assert term and info["collision"] and not info["is_success"]
    assert info["status"] == "collision"
    venv = gym.make_vec("spacearm/Capture-v0", num_envs=2, scenario=str(path),
                        vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    _, _, term, _, info = venv.step(np.zeros((2, *env.action_space.shape)))
    assert term.all() and list(info["status"]) == ["collision", "collision"]


def test_upper_case_controller_names_are_the_names(capsys):
    env = gym.make("spacearm/Tracking-v0", base_controller="CTC", t_final=0.01).unwrapped
    assert env.task.base_controller == "ctc"
    from spacearm.scenarios import load_scenario

    sc = load_scenario("paper")
    assert type(sc.controller("NSMCTC")).__name__ == "NSMCTC"
    assert cli(["simulate", "--controller", "CTC", "--t-final", "0.01", "--out", "o"]) == 0
    assert "CTC on the" in capsys.readouterr().out
    from spacearm.campaign import load_campaign

    (camp := __import__("pathlib").Path("c.toml")).write_text(
        '[campaign]\nname = "c"\nscenario = "paper-1khz"\ncontrollers = ["CTC", "Smc"]\n'
        'samples = 2\n')
    assert load_campaign(camp).controllers == ("ctc", "smc")
    assert cli(["simulate", "--controller", "LQR", "--out", "o2"]) == 2


# -- names ----------------------------------------------------------------------------------

def test_servicer_joints_are_named_by_their_axes():
    """x along the link: roll; y: pitch; z: yaw (each joint's axis at q = 0, in
    its link's frame, as written in the URDF)."""
    import xml.etree.ElementTree as ET

    from spacearm.models.robot import packaged_robots

    for name in ("servicer_7dof", "dual_arm_servicer"):
        root = ET.parse(packaged_robots()[name]).getroot()
        for j in root.iter("joint"):
            if j.get("type") != "revolute":
                continue
            axis = tuple(float(v) for v in j.find("axis").get("xyz").split())
            kind = j.get("name").rsplit("_", 1)[-1]
            want = {"roll": (1, 0, 0), "pitch": (0, 1, 0), "yaw": (0, 0, 1),
                    "elbow": (0, 1, 0)}[kind]
            assert axis == want, (name, j.get("name"), axis)
    r = Robot.packaged("servicer_7dof", base="free")
    assert r.joint_names == ("shoulder_yaw", "shoulder_pitch", "shoulder_roll", "elbow",
                             "forearm_roll", "wrist_pitch", "wrist_roll")


# -- campaign budget ------------------------------------------------------------------------

def test_the_step_limit_remedy_names_samples(capsys):
    assert cli(["campaign", "robustness", "--samples", "1000", "--out", "o"]) == 2
    line = one_line(capsys.readouterr().err)
    fit = re.search(r"--samples N: at most (\d+) fit", line)
    assert fit and "--max-steps" in line
    assert 0 < int(fit.group(1)) < 1000   # what fits depends on the campaign's controllers


# -- checks before the run ------------------------------------------------------------------

def _error(capsys, argv) -> str:
    assert cli(argv) == 2
    out = capsys.readouterr()
    return one_line(out.err)


def test_a_reference_outside_the_joint_limits_is_refused_before_the_run(capsys):
    line = _error(capsys, ["simulate", "--robot", "servicer_7dof", "--setpoint-deg",
                           "0,300,0,0,0,0,0",
                           "--out", "o"])
    assert "--setpoint-deg" in line and "joint 2 (shoulder_pitch)" in line
    assert "300 deg" in line and "[-270 deg, 270 deg]" in line   # the URDF's +-4.712 rad
    assert not __import__("os").path.exists("o")


def test_a_reference_beyond_the_velocity_limit_is_refused(capsys):
    """The sine A sin(w t - pi/2) (the paper's phase, the sine table's default)
    moves at A w sin(w t): 60 deg over 2 s peaks at 3.29 rad/s, and passes
    shoulder_yaw's 0.5 rad/s within the first 0.06 s."""
    line = _error(capsys, ["simulate", "--robot", "servicer_7dof", "--trajectory", "sine",
                           "--amplitude-deg", "60", "--period", "2", "--out", "o"])
    assert "--amplitude-deg, --period" in line and "joint 1 (shoulder_yaw)" in line
    assert "velocity limit 0.5 rad/s" in line
    # the speed named is the reference's at that time: A w sin(w t), w = pi
    t = float(line.split("at t = ")[1].split(" s")[0])
    v = float(line.split("moves at ")[1].split(" rad/s")[0])
    assert v == pytest.approx(np.radians(60) * np.pi * abs(np.sin(np.pi * t)), rel=1e-3)
    assert v > 0.5 and t < 0.06


def test_a_reference_beyond_the_effort_is_refused(capsys):
    """planar_3link held horizontal under g = 9.81: joint 1 carries
    9.81 (2 x 0.5 + 1.5 x 1.4 + 1 x 2.1) = 51.01 N m, over its 20 N m."""
    line = _error(capsys, ["simulate", "--robot", "planar_3link", "--base", "fixed",
                           "--gravity", "0,-9.81,0", "--setpoint-deg", "0", "--out", "o"])
    assert "joint 1 (joint1)" in line and "51.01 N m" in line and "20 N m" in line
    assert "tau_max" in line


def test_robot_info_lists_suggests_and_prints_limits(capsys):
    assert cli(["robot", "info"]) == 0
    out = capsys.readouterr().out
    for name, base in (("servicer_7dof", "free"), ("planar_3link", "planar"),
                       ("paper_2link", "fixed or planar"), ("dual_arm_servicer", "free")):
        assert f"{name}:" in out and f"meant for base {base}" in out, name
    line = _error(capsys, ["robot", "info", "servicer7dof"])
    assert "did you mean 'servicer_7dof'?" in line and "planar_3link" in line
    assert cli(["robot", "info", "planar_3link"]) == 0
    out = capsys.readouterr().out
    assert "base: planar" in out and "meant for base: planar" in out
    row = [ln for ln in out.splitlines() if ln.strip().startswith("joint2 ")][0]
    assert "-2.96706 rad (-170 deg)" in row and "20 N m" in row and "2 rad/s" in row


def test_servicers_default_to_their_base():
    assert Robot.packaged("servicer_7dof").base == "free"
    assert Robot.packaged("planar_3link").base == "planar"
    assert Robot.packaged("paper_2link").base == "fixed"
    assert Robot.packaged("servicer_7dof", base="fixed").base == "fixed"
    from spacearm.scenarios import build_scenario

    doc = {"scenario": {"name": "s", "t_final": 0.01, "dt": 1e-3, "sample_time": 1e-3},
           "robot": {"packaged": "servicer_7dof"}}
    assert build_scenario(doc, "<s>").plant.base == "free"
    doc["robot"]["base"] = "fixed"
    assert build_scenario(doc, "<s>").plant.base == "fixed"


def test_velocity_beyond_the_urdf_limit_is_a_warning_after_the_run(capsys):
    Path("fast.toml").write_text(   # the paper's CTC gains, faster than the fitted ones
        '[scenario]\nt_final = 0.5\ntrajectory = "setpoint"\nstart = "rest"\n'
        '[robot]\npackaged = "planar_3link"\ngravity = [0.0, 0.0, 0.0]\n'
        '[trajectory.setpoint]\nq_deg = 90.0\n[controllers.ctc]\nkp = 12.5\nkd = 12.5\n')
    assert cli(["simulate", "--scenario", "fast.toml", "--out", "o"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "warning: joint 2 (joint2) reached" in err[0]
    # the 90 deg step saturates the drives: the warning names the gains and their source
    assert "saturated at [actuator] tau_max; CTC gains kp = 12.5, kd = 12.5: " \
        "[controllers.ctc] of fast.toml" in err[1]
    import pandas as pd

    v = float(err[0].split("reached ")[1].split(" rad/s")[0])
    csv = pd.read_csv("o/timeseries.csv")
    assert v == pytest.approx(csv["qd2"].abs().max(), rel=1e-3) and v > 2.0


# -- one start state ------------------------------------------------------------------------

def test_python_and_cli_start_from_the_same_state(tmp_path):
    """A set-point of 20 deg on planar_3link: simulate (Python) and the CLI both
    start at rest at q = 0 (the first logged row), and move towards the set-point
    identically; start="reference" / --start reference start on it, with nothing
    to do (the error is zero throughout)."""
    import pandas as pd

    import spacearm as sa

    robot = Robot.packaged("planar_3link")
    ref = sa.SetPoint(q=tuple(np.radians([20.0] * 3)))
    # the CLI's gains: fitted to the robot for this reference (controllers.defaults)
    from spacearm.controllers import defaults

    ctc = defaults.controller("ctc", robot, ref, 0.2)
    r = sa.simulate(robot, ctc, ref, 0.2, 1e-3)
    assert np.array_equal(r.q[0], np.zeros(3)) and np.array_equal(r.qd[0], np.zeros(3))
    assert abs(r.e[0]).max() == pytest.approx(np.radians(20.0))
    assert cli(["simulate", "--robot", "planar_3link", "--setpoint-deg", "20", "--t-final",
                "0.2", "--out", "a"]) == 0
    csv = pd.read_csv("a/timeseries.csv")
    np.testing.assert_allclose(csv[["q1", "q2", "q3"]].to_numpy(), r.q, rtol=1e-9, atol=1e-12)
    on = sa.simulate(robot, sa.CTC(model=robot, sample_time=1e-3), ref, 0.2, 1e-3,
                     start="reference")
    assert abs(on.e).max() < 1e-12
    assert cli(["simulate", "--robot", "planar_3link", "--setpoint-deg", "20", "--t-final",
                "0.2", "--start", "reference", "--out", "b"]) == 0
    csv = pd.read_csv("b/timeseries.csv")
    assert csv[["e1", "e2", "e3"]].abs().to_numpy().max() < 1e-12
    with pytest.raises(sa.validation.SpacearmError, match="start: not with x0"):
        sa.simulate(robot, sa.CTC(model=robot), ref, 0.01, x0=robot.start_state(np.zeros(3)),
                    start="rest")


def test_a_scenario_says_where_it_starts(tmp_path, capsys):
    """The paper's scenario starts on its reference (at rest at 0 for the paper's
    sine: the same state); a set-point of 45 deg with start = 'rest' starts 45
    deg away, with --start reference on it."""
    from spacearm.scenarios import load_scenario, run

    sc = load_scenario("paper")
    assert sc.start == "reference"
    r = run(sc, "ctc", trajectory="setpoint", t_final=0.01)
    assert abs(r.e[0]).max() == 0.0
    r = run(sc, "ctc", trajectory="setpoint", t_final=0.01, start="rest")
    np.testing.assert_allclose(abs(r.e[0]), np.radians(45.0), rtol=1e-15)
    _, raw = load_document("paper")
    raw["scenario"]["start"] = "rest"
    path = tmp_path / "rest.toml"
    path.write_bytes(tomli_w.dumps(raw).encode())
    assert load_scenario(path).start == "rest"
    for extra, e0 in (([], 45.0), (["--start", "reference"], 0.0)):
        assert cli(["simulate", "--scenario", str(path), "--trajectory", "setpoint",
                    "--t-final", "0.01", "--out", f"o{len(extra)}", *extra]) == 0
        import pandas as pd

        first = pd.read_csv(f"o{len(extra)}/timeseries.csv").iloc[0]
        assert abs(first["e1"]) == pytest.approx(np.radians(e0), abs=1e-9)   # %.10g
    raw["scenario"]["initial_q_deg"] = [1.0, 2.0]
    path.write_bytes(tomli_w.dumps(raw).encode())
    line = _error(capsys, ["simulate", "--scenario", str(path), "--out", "x"])
    assert "[scenario] start: not with initial_q_deg" in line
