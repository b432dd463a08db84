"""The Cartesian impedance controller and the frame kinematics it runs on.

Numbers from outside the code under test:

* the frame's pose and Jacobian (models.chain) against Pinocchio's;
* on a fixed base with gravity, a Cartesian set-point reached (the target a
  pose of Pinocchio's forward kinematics);
* the stiffness seen at the tip: at rest under a constant wrench F at the
  tip, the statics ``J^T (K e + F) = 0`` give ``x - x_d = K^-1 F`` (the
  rotation: ``sin(angle) = M / K_r``), whatever the arm's inertia;
* on a free base, the law's internal torques keep the momentum (zero) while
  the gripper reaches its set-point relative to the base;
* one compiled step called from Python equals the kernel's logged torque.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacearm import SetPoint, SineDisturbance, simulate
from spacearm.controllers import Impedance
from spacearm.models import Robot
from spacearm.models.chain import frame_kinematics, pack_chain
from spacearm.simulation.once import ControllerSample
from spacearm.validation import SpacearmError

pin = pytest.importorskip("pinocchio")

GRAVITY = (0.0, -9.81, 0.0)
K = (400.0, 600.0, 500.0, 50.0, 50.0, 80.0)
D = (80.0, 80.0, 80.0, 8.0, 8.0, 10.0)


def _pin(robot: Robot):
    if robot.base == "free":
        model = pin.buildModelFromXML(robot.urdf, pin.JointModelFreeFlyer())
    else:
        model = pin.buildModelFromXML(robot.urdf)
    return model, model.createData()


def _pin_q(robot: Robot, model, q):
    qp = pin.neutral(model)
    qp[model.nq - robot.n_joints:] = q
    return qp


def _pin_frame(robot, model, data, q, link, point=(0.0, 0.0, 0.0)):
    """Pinocchio's pose (R, point) and Jacobian (6, n joints) of a point of a
    link, base-frame axes (the free flyer at the origin)."""
    qp = _pin_q(robot, model, q)
    fid = model.getFrameId(link)
    pin.computeJointJacobians(model, data, qp)
    pin.updateFramePlacements(model, data)
    oMf = data.oMf[fid]
    Jf = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, -robot.n_joints:]
    r = oMf.rotation @ np.asarray(point, float)
    Jp = Jf.copy()
    Jp[:3] = Jf[:3] - np.cross(r, Jf[3:].T).T     # v_p = v_o + w x r
    return oMf.rotation.copy(), oMf.translation + r, Jp


@pytest.mark.parametrize("name, base", [("servicer_7dof", "free"), ("servicer_7dof", "fixed"),
                                        ("planar_3link", "fixed")])
def test_frame_pose_and_jacobian_match_pinocchio(name, base):
    robot = Robot.packaged(name, base=base)
    model, data = _pin(robot)
    rng = np.random.default_rng(3)
    point = np.array([0.05, -0.02, 0.1])
    chain = pack_chain(robot, "end_effector", point)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, robot.n_joints)
        R, p, J = frame_kinematics(chain, q)
        Rp, pp, Jp = _pin_frame(robot, model, data, q, "end_effector", point)
        np.testing.assert_allclose(R, Rp, atol=1e-13)
        np.testing.assert_allclose(p, pp, atol=1e-13)
        np.testing.assert_allclose(J, Jp, atol=1e-13)


@pytest.mark.parametrize("name, base", [("servicer_7dof", "free"), ("servicer_7dof", "fixed"),
                                        ("planar_3link", "fixed"), ("planar_3link", "planar")])
def test_the_neutral_pose_numpy_matches_the_compiled_kinematics(name, base):
    """pack_chain folds the base bodies' neutral poses in with NumPy (nothing
    compiled at a scenario's load): the same poses as the compiled forward
    kinematics at the neutral configuration, for every body."""
    from spacearm.models import spatial as sp
    from spacearm.models.chain import _neutral_pose

    robot = Robot.packaged(name, base=base)
    topo, body = robot.tree.topo, robot.tree.body
    W = sp.make_workspace(topo.shape[0])
    sp.forward_kinematics(topo, body, robot.full_q(robot.neutral()), W)
    for b in range(topo.shape[0]):
        R, p = _neutral_pose(topo, body, b)
        np.testing.assert_allclose(R.ravel(), W[b, sp.W_OR:sp.W_OR + 9], atol=1e-15)
        np.testing.assert_allclose(p, W[b, sp.W_OP:sp.W_OP + 3], atol=1e-15)


def test_a_bad_link_or_a_base_link_is_refused_naming_it():
    robot = Robot.packaged("planar_3link", base="fixed")
    with pytest.raises(SpacearmError, match=r"^link: expected one of"):
        Impedance(robot, link="hand")
    with pytest.raises(SpacearmError, match=r"^link: 'base' is on the base"):
        Impedance(robot, link="base")
    with pytest.raises(SpacearmError, match=r"^stiffness: expected 6"):
        Impedance(robot, stiffness=(1.0, 2.0))


@pytest.fixture(scope="module")
def arm():
    robot = Robot.packaged("planar_3link", base="fixed", gravity=GRAVITY)
    model, data = _pin(robot)
    q_goal = np.array([0.4, 0.6, -0.5])
    R, p, J = _pin_frame(robot, model, data, q_goal, "end_effector")
    target = (*p, *Rotation.from_matrix(R).as_rotvec())
    ctrl = Impedance(robot, stiffness=K, damping=D, target=target, joint_damping=0.5)
    return robot, model, data, q_goal, (R, p, J), ctrl


def test_a_cartesian_set_point_is_reached_against_gravity(arm):
    robot, model, data, _, (R, p, _), ctrl = arm
    r = simulate(robot, ctrl, SetPoint(q=0.0), 8.0, start="rest")
    assert r.success, r.message
    Rf, pf, _ = _pin_frame(robot, model, data, r.q[-1], "end_effector")
    assert np.abs(pf - p).max() < 1e-9
    assert Rotation.from_matrix(Rf.T @ R).magnitude() < 1e-9
    assert np.abs(r.qd[-1]).max() < 1e-9
    # the logged position error starts at the distance to the target
    R0, p0, _ = _pin_frame(robot, model, data, r.q[0], "end_effector")
    assert r.internals["ep1"][0] == pytest.approx(np.linalg.norm(p - p0), rel=1e-12)


def test_the_stiffness_seen_at_the_tip_is_k(arm):
    """A constant wrench F = (Fx, Fy, Mz) at the tip (the joint torques
    -J^T F, held constant: T_d of M qdd + h + T_d = tau); at rest the tip
    has moved by K^-1 F_eq, F_eq the wrench those torques are at the rest
    pose (Pinocchio's J there); F_eq is F to first order in the deflection."""
    robot, model, data, q_goal, (R, p, J), ctrl = arm
    F = np.array([3.0, -5.0, 0.0, 0.0, 0.0, 1.5])
    Td = -J.T @ F
    dist = SineDisturbance(amplitude=0.0, omega=0.0, phase=0.0, bias=tuple(Td))
    r = simulate(robot, ctrl, SetPoint(q=0.0), 10.0, x0=robot.start_state(q_goal),
                 disturbance=dist)
    assert r.success, r.message
    assert np.abs(r.qd[-1]).max() < 1e-9
    Rf, pf, Jf = _pin_frame(robot, model, data, r.q[-1], "end_effector")
    planar = [0, 1, 5]                      # x, y and about z: the arm's plane
    F_eq = np.linalg.solve(Jf[planar].T, -Td)
    delta = pf - p
    np.testing.assert_allclose(delta[:2], F_eq[:2] / np.array(K[:2]), rtol=1e-9)
    angle = Rotation.from_matrix(R.T @ Rf).as_rotvec()[2]
    assert np.sin(angle) == pytest.approx(F_eq[2] / K[5], rel=1e-9)
    # and the constant force itself, to first order in the deflection
    np.testing.assert_allclose(F_eq[:2], F[:2], rtol=0.05)
    stiffness = -np.array(F[:2]) / -delta[:2]
    np.testing.assert_allclose(stiffness, K[:2], rtol=0.05)


def test_on_a_free_base_the_gripper_reaches_its_set_point_at_zero_momentum():
    robot = Robot.packaged("servicer_7dof", base="free")
    q0 = np.radians([0, 30, 0, 60, 0, 30, 0])
    probe = Impedance(robot)
    R, p, _ = probe.pose(q0 + np.radians([10, -8, 5, 10, 5, -6, 4]))
    target = (*p, *Rotation.from_matrix(R).as_rotvec())
    ctrl = Impedance(robot, stiffness=(300.0,) * 3 + (20.0,) * 3,
                     damping=(150.0,) * 3 + (2.0,) * 3, target=target, joint_damping=0.2)
    r = simulate(robot, ctrl, SetPoint(q=0.0), 6.0, x0=robot.start_state(q0))
    assert r.success, r.message
    n = robot.n_joints
    Rf, pf, _ = probe.pose(r.q[-1])
    R0, p0, _ = probe.pose(q0)
    assert np.linalg.norm(pf - p) < 1e-3 * np.linalg.norm(p0 - p)
    assert Rotation.from_matrix(Rf.T @ R).magnitude() < 1e-2
    # momentum: zero at the start, kept by internal torques
    nq = robot.nq
    P = np.array([np.concatenate(robot.momentum(x[:nq], x[nq:])) for x in r.x[::50]])
    scale = robot.total_mass * np.abs(r.x[:, nq + 6:]).max()
    assert np.abs(P).max() < 1e-10 * scale
    assert r.x.shape[1] == nq + robot.nv and n == 7


def test_one_step_from_python_is_the_kernels_torque(arm):
    robot, _, _, q_goal, _, ctrl = arm
    r = simulate(robot, ctrl, SetPoint(q=0.0), 0.01, start="rest")
    law = ControllerSample(ctrl)
    tau = law(0.0, r.q[0], r.qd[0], np.zeros(3))
    np.testing.assert_array_equal(tau, r.tau[0])


def test_simulate_command_runs_it_on_a_robot(tmp_path):
    out = tmp_path / "imp"
    p = subprocess.run([sys.executable, "-m", "spacearm", "simulate", "--robot", "planar_3link",
                        "--base", "fixed", "--controller", "impedance", "--trajectory",
                        "setpoint", "--setpoint-deg", "20", "--t-final", "2", "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert (out / "metrics.json").exists()


def test_fitted_gains_obey_the_sample_time_rule_and_converge():
    """defaults.fit_impedance on the servicer (fixed base): the sampled loop's
    fastest poles, recomputed from Pinocchio's M and frame Jacobian, within
    SAMPLE_SHARE of the sample rate; and a set-point run with those gains
    closes most of the frame's error."""
    from spacearm.controllers import defaults

    robot = Robot.packaged("servicer_7dof", base="fixed")
    model, data = _pin(robot)
    ref = SetPoint(q=0.1745)
    ctrl = defaults.controller("impedance", robot, ref, 6.0)
    q = np.full(robot.n_joints, 0.1745)          # where the law settles: the design pose
    M = pin.crba(model, data, _pin_q(robot, model, q))
    M = np.triu(M) + np.triu(M, 1).T
    _, _, J = _pin_frame(robot, model, data, q, "end_effector")
    Minv = np.linalg.inv(M)
    K, D = np.array(ctrl.stiffness), np.array(ctrl.damping)
    Dq = np.array(ctrl.joint_damping)
    Ts = ctrl.sample_time
    stiff = np.sqrt(np.max(np.abs(np.linalg.eigvals(Minv @ (J.T * K) @ J)))) * Ts
    damp = 0.5 * np.max(np.abs(np.linalg.eigvals(Minv @ ((J.T * D) @ J + np.diag(Dq))))) * Ts
    assert max(stiff, damp) <= defaults.SAMPLE_SHARE * (1 + 1e-6)
    r = simulate(robot, ctrl, ref, 6.0, start="rest")
    assert r.success, r.message
    assert r.internals["ep1"][-1] < 0.5 * r.internals["ep1"][0]
