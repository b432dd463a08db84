"""The first hour of a new user (issue 24): Gym's capture pointer and
collision status, controller names in any case, servicer_7dof's joint names,
the campaign's step-limit remedy, checks before the run, ``robot info``, one
start state.
"""

from __future__ import annotations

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
    assert "--samples N: at most 666 fit" in line and "--max-steps" in line
