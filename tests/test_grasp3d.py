"""The 3-D grasp (mission/gripper.py): the 7-DOF servicer's gripper spheres
against the tumbling target's handle through the contact law, on the Robot's
free-floating dynamics and the target's free-body motion, then the hold.

Checked: the whole system's momentum (the Robot's own ``momentum`` plus the
target's, from the stored states) through contact and hold to 1e-10 relative;
the integrator's momentum coordinates against the Robot's own RK4 step with
no contact; each outcome with its reason.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation
from test_approach3d import HANDLE, Q0, ROBOT, TARGET, TC, target

from spacearm.mission.approach import Approach3DSettings, plan_approach_3d
from spacearm.mission.contact import S_C, S_P, S_Q, ContactLaw
from spacearm.mission.gripper import Gripper, fly_grasp, gripper_from_table, target_state
from spacearm.mission.target import Fixture
from spacearm.models.robot import Robot
from spacearm.scenarios.schema import ScenarioError

LAW = ContactLaw(2e5, "hunt-crossley", 1.5, 0.5, 0.3, 1e-3)   # examples/target_upper_stage.toml
H = 1e-3
T0 = TC - 1.0


@pytest.fixture(scope="module")
def setup():
    """A plan whose fixture sits 3 cm deeper in the target than the true one
    (a fixture position error): the palm meets the bar before the jaws close."""
    planned = target(fixtures=(Fixture("handle", position=[-0.77, 0.0, 0.0],
                                       rotation=HANDLE.rotation, radius=0.015),))
    plan = plan_approach_3d(ROBOT, Q0, planned, Approach3DSettings(
        t_capture=TC, replan_rate=0.0, hold_time=1.0), 0.002)
    sp = CubicHermiteSpline(plan.t_plan, plan.z, plan.zd, axis=0)
    z = sp(T0)
    z[3:7] /= np.linalg.norm(z[3:7])
    v = ROBOT.zero_momentum_velocity(z, sp(T0, 1)[7:])
    Hs = ROBOT.generalized_inertia(z)
    nj = ROBOT.n_joints

    def control(t, q, v):   # the plan's torque and a joint PD (internal torques)
        qr = np.array([np.interp(t, plan.t, plan.q[:, j]) for j in range(nj)])
        qdr = np.array([np.interp(t, plan.t, plan.qd[:, j]) for j in range(nj)])
        ff = np.array([np.interp(t, plan.t_plan, plan.tau[:, j]) for j in range(nj)])
        return ff + Hs @ (40.0 * (qr - q[7:]) + 12.0 * (qdr - v[6:]))

    return z, v, control


def truth_state(tgt=TARGET, dv=(0.0, 0.0, 0.0)):
    com, quat, rate = tgt.state_at(T0)
    return target_state(tgt, com, tgt.velocity + np.asarray(dv), quat, rate)


def drift(run) -> tuple[float, float]:
    P = run.momentum
    lin = np.abs(P[:, :3] - P[0, :3]).max() / np.linalg.norm(P[0, :3])
    ang = np.abs(P[:, 3:] - P[0, 3:]).max() / np.linalg.norm(P[0, 3:])
    return float(lin), float(ang)


def test_contact_then_hold_conserves_momentum(setup):
    z, v, control = setup
    run = fly_grasp(ROBOT, z, v, TARGET, truth_state(), HANDLE, LAW, Gripper(), control, T0,
                    1.6, h=H)
    assert run.success and T0 < run.t_closure < TC + 0.5
    before = run.t < run.t_closure
    assert run.contact_force[before].max() > 1.0          # the palm touched the bar first
    assert run.hold_force[~before].max() > 0.0
    lin, ang = drift(run)
    assert lin < 1e-10 and ang < 1e-10                   # ~1e-14 measured
    # held: the bar's centre stays at the gripper's origin (within the hold's give)
    q, s = run.q[-1], run.target[-1]
    T = ROBOT.frame_pose(q, "end_effector")
    bar = s[S_C:S_C + 3] + Rotation.from_quat(s[S_Q:S_Q + 4]).apply(HANDLE.position - TARGET.com)
    assert np.linalg.norm(T[:3, 3] - bar) < 0.03


def test_momentum_coordinates_match_the_robots_step(setup):
    """No contact (the target far off): the grasp integrator (momentum and
    joint rates as its state) follows the Robot's own RK4 (q, v)."""
    z, v, _ = setup
    tau = np.array([0.5, -0.3, 0.2, 0.4, 0.01, -0.02, 0.005])
    far = truth_state()
    far[S_C:S_C + 3] += [0.0, 0.0, 3.0]
    run = fly_grasp(ROBOT, z, v, TARGET, far, HANDLE, LAW, Gripper(), lambda t, q, v: tau, T0,
                    0.2, h=H)
    q, vv = ROBOT.step(z, v, tau, H, n=200)
    assert np.abs(run.q[-1] - q).max() < 1e-9 and np.abs(run.v[-1] - vv).max() < 1e-9
    assert run.outcome == "missed" and run.contact_force.max() == 0.0


def test_missed(setup):
    z, v, control = setup
    off = Fixture("handle", position=[-0.80, 0.0, 0.35], rotation=HANDLE.rotation,
                  radius=0.015)   # the true bar 35 cm along its axis from the planned one
    run = fly_grasp(ROBOT, z, v, target(fixtures=(off,)), truth_state(), off, LAW, Gripper(),
                    control, T0, 1.4, h=H)
    assert run.outcome == "missed" and not run.success


def test_pushed_away(setup):
    """A light (20 kg) body coming at the gripper at 0.15 m/s: the bar passes
    the jaws too fast to close, hits the palm (3 cm behind the closure zone's
    centre, so that the bounce happens outside the zone) and bounces off."""
    z, v, control = setup
    light = target(mass=20.0, inertia=TARGET.inertia / 15.0)
    axis = ROBOT.frame_pose(z, "end_effector")[:3, 0]
    run = fly_grasp(ROBOT, z, v, light, truth_state(light, -0.15 * axis), HANDLE, LAW,
                    Gripper(palm_gap=0.03), control, T0, 2.5, h=H, stop_on_outcome=True)
    assert run.outcome == "pushed away"
    assert run.contact_force.max() > 0.0
    vt = run.target[-1, S_P:S_P + 3] / 20.0
    assert vt @ axis > 0.0          # moving away along the approach axis


def test_force_limit(setup):
    z, v, control = setup
    run = fly_grasp(ROBOT, z, v, TARGET, truth_state(), HANDLE, LAW, Gripper(force_limit=5.0),
                    control, T0, 1.6, h=H, stop_on_outcome=True)
    assert run.outcome == "force limit" and max(run.contact_force.max(),
                                                run.hold_force.max()) > 5.0


def test_joint_limit(setup):
    z, v, control = setup
    tree = ROBOT.tree
    upper = tree.upper.copy()
    j = 3                                     # the elbow, which moves during the approach
    traj = fly_grasp(ROBOT, z, v, TARGET, truth_state(), HANDLE, LAW, Gripper(), control, T0,
                     0.5, h=H)
    qj = traj.q[:, 7 + j]
    upper[j] = qj[0] + 0.5 * (qj.max() - qj[0]) if qj.max() > qj[0] else qj[0] + 1e-3
    lower = tree.lower.copy()
    if not qj.max() > qj[0]:
        lower[j] = qj[0] - 0.5 * (qj[0] - qj.min())
    tight = Robot(dataclasses.replace(tree, upper=upper, lower=lower), ROBOT.gravity,
                  ROBOT.source, ROBOT.urdf)
    run = fly_grasp(tight, z, v, TARGET, truth_state(), HANDLE, LAW, Gripper(), control, T0,
                    0.5, h=H, stop_on_outcome=True)
    assert run.outcome == "joint limit"


def test_gripper_table_and_bad_input():
    assert gripper_from_table({"force_limit": 80.0}).force_limit == 80.0
    with pytest.raises(ScenarioError, match="capture_speed") as err:
        gripper_from_table({"capture_speed": -1.0})
    assert "\n" not in str(err.value)
    planar = Robot.packaged("planar_3link", base="planar")
    with pytest.raises(Exception, match="free base"):
        fly_grasp(planar, planar.neutral(), np.zeros(planar.nv), TARGET, truth_state(), HANDLE,
                  LAW, Gripper(), lambda t, q, v: np.zeros(3), 0.0, 0.01)


def test_gripper_wrench_on_the_aba_changes_the_momentum_by_the_wrench(setup):
    """The contact enters the Robot as J^T w: the momentum rate that the ABA
    then implies (Robot.momentum over a short RK4 step, from q, v alone) is
    the wrench, moved to the world origin (the integrator carries the
    momentum as a state, so this is what makes its conservation physical)."""
    z, v, _ = setup
    f, t = np.array([3.0, -2.0, 1.5]), np.array([0.2, 0.1, -0.3])
    J = ROBOT.jacobian(z, "end_effector")
    pg = ROBOT.frame_pose(z, "end_effector")[:3, 3]
    gen = J.T @ np.concatenate([f, t])
    dt = 1e-6
    q1, v1 = ROBOT.step(z, v, gen, dt)
    q0, v0 = ROBOT.step(z, v, gen, -dt)
    rate = (np.concatenate(ROBOT.momentum(q1, v1)) - np.concatenate(ROBOT.momentum(q0, v0)))
    rate /= 2 * dt
    expected = np.concatenate([f, np.cross(pg, f) + t])
    assert np.abs(rate - expected).max() < 1e-6 * np.abs(expected).max()
