"""MJCF through MuJoCo's compiler, checked against MuJoCo's own dynamics.

Every MJCF model that MuJoCo's Python package ships (``mujoco/testdata``)
and Gymnasium's MuJoCo models (a 2-DOF and a 7-DOF arm, hoppers, walkers, a
quadruped and a humanoid on a free base), plus an arm written here with the
features the compiler resolves (several joints per body, ``ref``, inertias
from geoms, defaults, euler angles): each loads or gives a one-line error
naming the file and the joint; where it loads, the mass matrix
(``mj_fullM``), the bias forces (``qfrc_bias``) and the forward dynamics
(``qacc`` under ``qfrc_applied``) agree with MuJoCo's to 1e-10 relative, with
contacts, constraints, passive forces (damping, springs) and actuation
disabled and armature zeroed (spacearm does not model them).

MuJoCo's free joint differs in one convention: its linear velocity is in the
world frame (spacearm's, as Pinocchio's, in the body frame), so the free
base's velocity is mapped, v_mj = T v, T = diag(R, I): M = T^T M_mj T,
b = T^T (b_mj + M_mj T' v) with T' v = (R (w x v_lin), 0).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from spacearm.models.mjcf import HINGE, SLIDE  # noqa: E402
from spacearm.models.robot import Robot  # noqa: E402
from spacearm.validation import SpacearmError  # noqa: E402

RTOL = 1e-10
pytestmark = pytest.mark.filterwarnings("ignore::spacearm.models.urdf.URDFWarning")


def _shipped() -> list[Path]:
    files = sorted(Path(os.path.dirname(mujoco.__file__), "testdata").glob("*.xml"))
    try:
        import gymnasium
        files += sorted(Path(os.path.dirname(gymnasium.__file__), "envs", "mujoco",
                             "assets").glob("*.xml"))
    except ImportError:
        pass
    return files


ARM = """<mujoco model="arm written here">
  <compiler angle="degree" eulerseq="zyx" inertiafromgeom="true"/>
  <option gravity="0.3 -0.2 -9.81"/>
  <default><geom density="800"/><joint damping="0.5" armature="0.01"/></default>
  <worldbody>
    <body name="base" pos="0 0 0.1">
      <geom type="cylinder" size="0.1 0.05"/>
      <body name="shoulder" pos="0 0 0.1" euler="10 20 30">
        <joint name="yaw" type="hinge" axis="0 0 1"/>
        <joint name="pitch" type="hinge" axis="0 1 0" pos="0 0 0.05" ref="15"
               range="-90 90" limited="true"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.04"/>
        <body name="fore" pos="0.4 0 0">
          <joint name="elbow" type="hinge" axis="0.2 1 0.1"/>
          <geom type="box" size="0.15 0.03 0.02" pos="0.15 0 0"/>
          <body name="slider" pos="0.3 0 0">
            <joint name="extend" type="slide" axis="1 0 0" ref="0.02"/>
            <inertial pos="0.01 0.02 0" mass="0.3" fullinertia="1e-3 2e-3 2.5e-3 1e-4 0 2e-4"/>
            <body name="wrist" pos="0.05 0 0" quat="0.9 0.1 0.3 0.2">
              <joint name="roll" type="hinge" axis="1 0 0"/>
              <geom type="sphere" size="0.03" pos="0.02 0 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


def _disable(m):
    f = mujoco.mjtDisableBit
    m.opt.disableflags |= (f.mjDSBL_CONTACT | f.mjDSBL_CONSTRAINT | f.mjDSBL_DAMPER
                           | f.mjDSBL_SPRING | f.mjDSBL_ACTUATION | f.mjDSBL_LIMIT
                           | f.mjDSBL_EQUALITY | f.mjDSBL_FRICTIONLOSS)
    m.dof_armature[:] = 0.0


def _compare(path: Path, rng, n_states: int = 3) -> dict:
    robot = Robot.from_mjcf(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    _disable(m)
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)   # the constant inertia of "simple" dofs (dof_M0) without armature
    free = robot.base == "free"
    nb = robot.n_base
    # our velocity index of each MuJoCo dof, and each joint's qpos address
    vmap = np.zeros(m.nv, dtype=int)
    joints = []
    for j in range(m.njnt):
        jt = int(m.jnt_type[j])
        if jt in (HINGE, SLIDE):
            k = robot.joint_names.index(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
                                        or f"joint{j}")
            vmap[m.jnt_dofadr[j]] = nb + k
            joints.append((k, int(m.jnt_qposadr[j])))
        else:
            vmap[m.jnt_dofadr[j]:m.jnt_dofadr[j] + 6] = np.arange(6)
    errs = {"M": 0.0, "bias": 0.0, "qacc": 0.0}
    for _ in range(n_states):
        q = robot.neutral()
        qpos = m.qpos0.copy()
        if free:
            q[:3] = rng.normal(size=3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
            qpos[:3] = q[:3]
            qpos[3:7] = [q[6], q[3], q[4], q[5]]   # (w, x, y, z)
        for k, adr in joints:
            q[robot.base_type.nq + k] = rng.uniform(-1.0, 1.0)
            qpos[adr] = m.qpos0[adr] + q[robot.base_type.nq + k]
        v = rng.normal(size=robot.nv)
        tau = rng.normal(size=robot.nv)
        T = np.eye(robot.nv)
        Tdv = np.zeros(robot.nv)
        if free:
            R = robot.frame_pose(q, robot.link_names[0])[:3, :3]
            T[:3, :3] = R
            Tdv[:3] = R @ np.cross(v[3:6], v[:3])
        P = np.zeros((m.nv, robot.nv))   # MuJoCo's dof i is our coordinate vmap[i]
        P[np.arange(m.nv), vmap] = 1.0
        Tm = P @ T
        d.qpos[:] = qpos
        d.qvel[:] = Tm @ v
        d.qfrc_applied[:] = np.linalg.solve(Tm.T, tau)   # the same power: Tm^T f = tau
        mujoco.mj_forward(m, d)
        Mmj = np.zeros((m.nv, m.nv))
        try:
            mujoco.mj_fullM(m, d, Mmj)          # MuJoCo 4: (m, d, dst)
        except TypeError:
            mujoco.mj_fullM(m, Mmj, d.qM)       # MuJoCo 3: (m, dst, qM)
        M = Tm.T @ Mmj @ Tm
        b = Tm.T @ (d.qfrc_bias + Mmj @ (P @ Tdv))
        a = np.linalg.solve(Tm, d.qacc - P @ Tdv)

        def rel(x, y):
            return float(np.max(np.abs(x - y)) / max(np.max(np.abs(y)), 1e-300))

        errs["M"] = max(errs["M"], rel(robot.mass_matrix(q), M))
        errs["bias"] = max(errs["bias"], rel(robot.bias_forces(q, v), b))
        errs["qacc"] = max(errs["qacc"], rel(robot.forward_dynamics(q, v, tau), a))
    return errs


REFUSED = {"model.xml": "a free joint is supported only on the one top-level body"}


@pytest.mark.parametrize("path", _shipped(), ids=lambda p: p.name)
def test_shipped_mjcf_agrees_with_mujoco(path, rng):
    if path.name in REFUSED:
        with pytest.raises(SpacearmError, match=REFUSED[path.name]) as info:
            Robot.from_mjcf(path)
        assert "\n" not in str(info.value) and str(path) in str(info.value)
        return
    robot = Robot.from_mjcf(path)
    if robot.nv == 0:
        return
    for quantity, err in _compare(path, rng).items():
        assert err < RTOL, f"{path.name}: {quantity} differs by {err:.2e}"


def test_an_arm_with_what_the_compiler_resolves(tmp_path, rng):
    path = tmp_path / "arm.xml"
    path.write_text(ARM)
    with pytest.warns(UserWarning, match="ignored .*armature of 5 joint"):
        robot = Robot.from_mjcf(path)
    assert robot.joint_names == ("yaw", "pitch", "elbow", "extend", "roll")
    assert robot.base == "fixed" and robot.gravity.tolist() == [0.3, -0.2, -9.81]
    lo, hi = robot.joint_limits   # MuJoCo's range, relative to ref
    assert lo[1] == pytest.approx(np.radians(-105)) and hi[1] == pytest.approx(np.radians(75))
    for quantity, err in _compare(path, rng).items():
        assert err < RTOL, f"{quantity} differs by {err:.2e}"
    # on a free base (not in the file): loads, and holds the body as the root
    free = Robot.from_mjcf(path, base="free")
    assert free.base == "free" and free.nv == 11


def test_ball_joints_and_bad_files_are_one_line(tmp_path):
    ball = tmp_path / "ball.xml"
    ball.write_text('<mujoco><worldbody><body name="b"><joint name="sph" type="ball"/>'
                    '<geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(SpacearmError, match="joint 'sph': ball joints are not supported"):
        Robot.from_mjcf(ball)
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='hinge' axis='0 0 0'/>")
    with pytest.raises(SpacearmError, match="bad.xml: not a valid MJCF") as info:
        Robot.from_mjcf(bad)
    assert "\n" not in str(info.value)
    with pytest.raises(SpacearmError, match="cannot read"):
        Robot.from_mjcf(tmp_path / "none.xml")


def test_fixed_base_model_of_an_mjcf_free_flyer(rng):
    path = next(p for p in _shipped() if p.name == "ant.xml") if any(
        p.name == "ant.xml" for p in _shipped()) else None
    if path is None:
        pytest.skip("gymnasium's models are not installed")
    robot = Robot.from_mjcf(path)
    assert robot.base == "free" and robot.n_joints == 8
    fixed = robot.fixed_base_model()
    assert fixed.base == "fixed" and fixed.n_joints == 8


def test_robot_info_and_simulate_take_mjcf(tmp_path, capsys):
    import json

    from hostile import cli

    arm = tmp_path / "arm.xml"
    arm.write_text(ARM)
    assert cli(["robot", "info", str(arm)]) == 0
    out, err = capsys.readouterr()
    assert "base: fixed; 5 joints" in out and "<- yaw (revolute" in out
    assert "pitch (revolute" in out and "armature of 5 joint(s)" in err
    assert cli(["robot", "info", str(arm), "--base", "free", "--json"]) == 0
    doc = json.loads(capsys.readouterr()[0])
    assert doc["base"] == "free" and doc["nv"] == 11 and doc["links"][0]["name"] == "base"
    out_dir = tmp_path / "run"
    # joint 4 is a slide: SI values per joint (rad, m), a -deg value is refused
    assert cli(["simulate", "--robot", str(arm), "--controller", "ctc", "--setpoint-deg", "5",
                "--t-final", "0.5", "--out", str(out_dir)]) == 2
    assert "joint 4 (extend) is prismatic" in capsys.readouterr()[1]
    assert cli(["simulate", "--robot", str(arm), "--controller", "ctc", "--setpoint",
                "0.0873,0.0873,0.0873,0.02,0.0873", "--t-final", "0.5",
                "--out", str(out_dir)]) == 0
    metrics = json.loads((out_dir / "metrics.json").read_text())
    assert metrics["success"] is True
    assert cli(["robot", "info", str(arm), "--mimic", "couple"]) == 2
    assert "apply to URDF files only" in capsys.readouterr()[1]
