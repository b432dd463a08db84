"""The capture mission and Capture-v0 on robots other than the paper's arm.

A three-link planar arm on a planar base, and the 7-DOF servicer on a free
base (a 3-D approach to the debris' plane, J* of a redundant arm): the plan
meets the grasp point, the grasp conserves the linear and angular momentum of
chaser and debris (the impulses are internal), and the environment observes
the gripper where the Robot's own kinematics put it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacearm.mission.capture import grasp
from spacearm.mission.debris import Debris
from spacearm.mission.run import fly
from spacearm.mission.scenario import build_capture
from spacearm.models import Robot

COMMON = """
[scenario]
kind = "capture"
dt = 0.001
sample_time = 0.001
[debris]
mass = 2.0
radius = 0.2
spin_deg_s = 10.0
velocity = [-0.01, 0.0]
[approach]
t_capture = 3.0
[stow]
duration = 1.0
hold = 0.5
[actuator]
on_limit = "saturate"
[controllers.ctc]
kp = 25.0
kd = 10.0
"""

ROBOTS = {
    "planar": ('packaged = "planar_3link"\nbase = "planar"', "centre = [1.0, 1.6]",
               "[-20.0, 60.0, 40.0]", "[-10.0, 70.0, 50.0]"),
    "free": ('packaged = "servicer_7dof"\nbase = "free"', "centre = [2.0, 1.0]\nplane_z = 0.2",
             "[-20.0, 0.0, 0.0, 60.0, 0.0, 40.0, 0.0]",
             "[-10.0, 0.0, 0.0, 70.0, 0.0, 50.0, 0.0]"),
}


def scenario(which: str):
    import tomllib

    robot, centre, q0, stow = ROBOTS[which]
    text = COMMON.replace("[debris]", f"[robot]\n{robot}\n[debris]\n{centre}")
    text = text.replace("t_capture = 3.0", f"t_capture = 3.0\nq0_deg = {q0}")
    text = text.replace("duration = 1.0", f"duration = 1.0\nq_deg = {stow}")
    return build_capture(tomllib.loads(text), f"<{which}>")


@pytest.fixture(scope="module", params=["planar", "free"])
def mission(request):
    sc = scenario(request.param)
    plan = sc.plan()
    return sc, plan, fly(sc, "ctc", plan, sweep=False)


def test_the_plan_meets_the_grasp_point_with_its_velocity(mission):
    sc, plan, _ = mission
    m = sc.model
    d = 2 if m.base == "planar" else 3
    q = np.concatenate([plan.base[-1], plan.q[-1]])
    ee = m.frame_pose(q, sc.gripper)[:d, 3]
    v = m.generalized_jacobian(q, sc.gripper)[:d] @ plan.qd[-1]
    g, vg, _ = (a[:d] for a in sc.debris.grasp_point_3d(sc.t_capture))
    assert np.linalg.norm(ee - g) < 1e-4
    assert np.linalg.norm(v - vg) < 1e-4
    assert plan.q.shape[1] == m.n_joints


def test_the_chaser_captures_and_the_stack_keeps_its_momentum(mission):
    sc, _, run = mission
    assert run.phase in ("stow", "done"), run.message    # captured (the stow may fail:
    imp = run.impact                                     # its model lacks the debris)
    assert imp.position_error < sc.tol_pos and imp.velocity_error < sc.tol_vel
    assert imp.linear_momentum_error < 1e-10 and imp.angular_momentum_error < 1e-10
    # nothing external acts after the capture either: the combined plant's momentum holds
    plant, x = imp.plant, run.stow.x
    P0, L0 = plant.momentum(x[0, :plant.nq], x[0, plant.nq:])
    P1, L1 = plant.momentum(x[-1, :plant.nq], x[-1, plant.nq:])
    scale = max(np.linalg.norm(P0), np.linalg.norm(L0), 1e-3)
    # RK4's truncation at 1 ms: the free base's wrist spins at up to ~3.5 rad/s
    # after this short stow, (w dt)^5 ~ 5e-13 per step over 1500 steps
    assert np.linalg.norm(P1 - P0) < 1e-7 * scale and np.linalg.norm(L1 - L0) < 1e-7 * scale
    m = run.metrics
    assert len(m["peak_torque_Nm"]) == sc.plant.n_joints
    assert len(m["after_capture"]["settling_time_s"]) == sc.plant.n_joints
    if sc.plant.base == "planar":
        assert run.success, run.message


@pytest.mark.parametrize("trial", range(3))
def test_the_grasp_conserves_momentum_on_a_free_base(trial):
    """Any state of the servicer (not at zero momentum), any debris motion: the
    combined plant's momentum after the impact is the chaser's plus the
    debris' before, and its mass matrix is the chaser's plus the debris' as a
    rigid body of the gripper's link."""
    rng = np.random.default_rng(50 + trial)
    robot = Robot.packaged("servicer_7dof", base="free")
    q = robot.neutral()
    axis = rng.normal(size=3)
    angle = rng.uniform(0, 1)
    q[3:7] = np.r_[np.sin(angle / 2) * axis / np.linalg.norm(axis), np.cos(angle / 2)]
    q[:3] = rng.uniform(-1, 1, 3)
    q[7:] = rng.uniform(-1.5, 1.5, 7)
    v = rng.uniform(-0.3, 0.3, robot.nv)
    ee = robot.frame_pose(q, "end_effector")[:3, 3]
    r = rng.uniform(0.1, 0.4)
    u = rng.normal(size=2)
    u /= np.linalg.norm(u)
    debris = Debris(mass=rng.uniform(1, 50), radius=r, inertia=rng.uniform(0.05, 5),
                    spin=rng.uniform(-1, 1), centre=tuple(ee[:2] + r * u),
                    velocity=tuple(rng.uniform(-0.2, 0.2, 2)),
                    grasp_angle=math.atan2(-u[1], -u[0]), t_capture=2.0, plane_z=float(ee[2]))
    imp = grasp(robot, np.concatenate([q, v]), debris, 2.0)
    assert imp.position_error < 1e-12
    P, L = robot.momentum(q, v)
    c = debris.centre_3d(2.0)
    p_d = debris.mass * np.r_[debris.velocity, 0.0]
    L_d = debris.inertia_tensor() @ np.r_[0.0, 0.0, debris.spin] + np.cross(c, p_d)
    P2, L2 = imp.plant.momentum(q, imp.x_plus[robot.nq:])
    np.testing.assert_allclose(P2, P + p_d, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(L2, L + L_d, rtol=1e-10, atol=1e-12)
    J = robot.jacobian(q, "end_effector", imp.payload.offset)
    D = np.zeros((6, 6))
    D[:3, :3] = debris.mass * np.eye(3)
    R = robot.frame_pose(q, "end_effector")[:3, :3]
    D[3:, 3:] = R @ imp.payload.inertia @ R.T
    np.testing.assert_allclose(imp.plant.mass_matrix(q), robot.mass_matrix(q) + J.T @ D @ J,
                               rtol=1e-12, atol=1e-10)
    assert imp.energy_after <= imp.energy_before * (1 + 1e-12)


def test_capture_env_observes_the_gripper_where_the_robot_puts_it():
    """The compiled observation (tree kinematics, point motion) against the
    Robot's Python kinematics (forward kinematics, point Jacobian)."""
    gym = pytest.importorskip("gymnasium")
    import spacearm  # noqa: F401  (registers the environments)

    sc = scenario("free")
    env = gym.make("spacearm/Capture-v0", scenario=sc, base_controller="ctc")
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, *_ = env.step(rng.uniform(-1, 1, sc.plant.n_joints))
    task = env.unwrapped.task
    x = np.array(env.unwrapped._batch.state(0))
    robot = env.unwrapped._sample.plant
    q, v = x[:robot.nq], x[robot.nq:]
    ee = robot.frame_pose(q, sc.gripper)[:3, 3]
    vee = robot.jacobian(q, sc.gripper)[:3] @ v
    g, vg, _ = sc.debris.grasp_point_3d(env.unwrapped.t)
    names = task.obs_names
    assert names[:6] == ("dx", "dy", "dz", "dvx", "dvy", "dvz") and len(obs) == len(names)
    np.testing.assert_allclose(obs[:3], g - ee, atol=1e-12)
    np.testing.assert_allclose(obs[3:6], vg - vee, atol=1e-12)
    n = robot.n_joints
    np.testing.assert_array_equal(obs[6:6 + n], robot.joint_state(x)[0])
