"""The 3-D approach (mission/approach.py) on the packaged 7-DOF servicer with a
free base: the gripper meets a tumbling target's fixture at t_c.

Checked from outside the planner: the final pose and twist by Pinocchio (its
own URDF parser, forward kinematics, CRBA and frame velocity; the base
velocity from its mass matrix at zero momentum) against the fixture from
``Target.state_at`` (not the planner's prediction grid); the momentum of the
free-floating system along the plan (Pinocchio) and along a simulation of the
Robot's forward dynamics under the plan's torques; each pre-flight check
refusing a bad scenario with its key.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacearm.mission.approach import (
    GRIP_IN_FIXTURE,
    Approach3DSettings,
    FixtureMotion,
    PoseReference,
    approach_from_table,
    plan_approach_3d,
    predictor_from_track,
)
from spacearm.mission.estimation import TargetFilter
from spacearm.mission.planning import PlanningError
from spacearm.mission.sensing import PoseSensor
from spacearm.mission.target import Fixture, Target
from spacearm.models.robot import Robot
from spacearm.scenarios.schema import ScenarioError
from spacearm.simulation import JointLimits

ROBOT = Robot.packaged("servicer_7dof", base="free")
Q0 = np.array([0.0, -0.9, 0.0, 1.8, 0.0, -0.9, 0.0])
TC = 12.0
STEP = 0.002
_Rz = Rotation.from_euler("z", 12, degrees=True).as_matrix()
HANDLE = Fixture("handle", position=[-0.80, 0.0, 0.0],
                 rotation=Rotation.from_euler("z", 180, degrees=True).as_matrix(), radius=0.015)


def target(**kw) -> Target:
    """The upper stage of examples/target_upper_stage.toml (1.5 x 1.0 x 0.8 m,
    300 kg, about 3 deg/s about a non-principal axis), its handle facing the
    servicer."""
    args = dict(mass=300.0, inertia=_Rz @ np.diag([41.0, 72.25, 81.25]) @ _Rz.T,
                com=[0.0, 0.0, 0.02], position=[3.3, 0.2, -0.3], velocity=[-0.005, 0.0, 0.002],
                attitude=Rotation.from_euler("xyz", [5, -5, -10], degrees=True).as_quat(),
                rate=np.radians([1.2, 2.0, 1.8]), fixtures=(HANDLE,))
    args.update(kw)
    return Target(**args)


TARGET = target()


@pytest.fixture(scope="module")
def plan():
    return plan_approach_3d(ROBOT, Q0, TARGET, Approach3DSettings(t_capture=TC, replan_rate=0.0),
                            STEP)


def truth_goal(tgt: Target, t: float):
    """The gripper's goal at t from the target's own propagation."""
    com, quat, rate = tgt.state_at(t)
    p, v, F = tgt.fixture_motion(com, quat, rate)
    return p, F @ GRIP_IN_FIXTURE, v, Rotation.from_quat(quat).apply(rate)


def test_reference_blend_is_smooth_and_ends_on_the_goal():
    """The pose reference's twist is the derivative of its pose (central
    differences), and at t_c it is the goal's pose and twist."""
    motion = FixtureMotion.truth(TARGET, HANDLE, TC + 1)
    ref = PoseReference([2.0, 0.1, 0.3], Rotation.from_euler("xyz", [0.3, -0.2, 0.5]).as_matrix(),
                        TC)
    ref.add(0.0, lambda t: motion.goal(t, TC, 0.3, 3.0))
    for t in (0.5, 4.0, 10.0, 11.5):
        h = 1e-4
        (p1, R1, _, _), (p2, R2, _, _) = ref(t - h), ref(t + h)
        _, _, v, w = ref(t)
        assert np.allclose((p2 - p1) / (2 * h), v, atol=1e-7)
        assert np.allclose(Rotation.from_matrix(R2 @ R1.T).as_rotvec() / (2 * h), w, atol=1e-7)
    p, R, v, w = ref(TC)
    g = truth_goal(TARGET, TC)
    assert np.linalg.norm(p - g[0]) < 1e-9 and np.abs(R - g[1]).max() < 1e-9
    assert np.linalg.norm(v - g[2]) < 1e-9 and np.linalg.norm(w - g[3]) < 1e-9


def test_noise_free_plan_meets_the_fixture_by_pinocchio(plan):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(ROBOT.urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    fid = model.getFrameId("end_effector")
    z, qd = plan.z[-1], plan.zd[-1, 7:]
    M = pin.crba(model, data, z)
    M = np.triu(M) + np.triu(M, 1).T
    vb = -np.linalg.solve(M[:6, :6], M[:6, 6:] @ qd)      # zero momentum
    v = np.concatenate([vb, qd])
    pin.forwardKinematics(model, data, z, v)
    pin.updateFramePlacements(model, data)
    T = data.oMf[fid]
    tw = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    p, R, vg, wg = truth_goal(TARGET, TC)
    assert np.linalg.norm(T.translation - p) < 1e-6                 # position [m]
    axis = T.rotation[:, 0]                                          # the approach axis
    assert math.atan2(np.linalg.norm(np.cross(axis, R[:, 0])), axis @ R[:, 0]) < 1e-6
    assert np.linalg.norm(Rotation.from_matrix(R @ T.rotation.T).as_rotvec()) < 1e-6
    assert np.linalg.norm(tw.linear - vg) < 1e-5                     # zero relative velocity
    assert np.linalg.norm(tw.angular - wg) < 1e-5
    assert plan.errors["position_error_m"] < 1e-6
    # the plan's base moved (its recoil is in the plan) ...
    assert np.linalg.norm(plan.z[-1, :3] - plan.z[0, :3]) > 1e-3
    # ... and the free-floating system's momentum is zero all along: the base
    # rate from the plan's own base path (central differences of its poses,
    # Pinocchio's difference), the momentum from Pinocchio's mass matrix
    h = plan.t_plan[1] - plan.t_plan[0]
    residual, scale = [], []
    for k in range(1, len(plan.t_plan) - 1, 37):
        M = pin.crba(model, data, plan.z[k])
        M = np.triu(M) + np.triu(M, 1).T
        vb = pin.difference(model, plan.z[k - 1], plan.z[k + 1])[:6] / (2 * h)
        qd = plan.zd[k, 7:]
        residual.append(np.linalg.norm(M[:6, :6] @ vb + M[:6, 6:] @ qd))
        scale.append(np.linalg.norm(M[:6, 6:] @ qd))   # what the recoil cancels
    assert max(residual) < 1e-3 * max(scale)   # the differences' O(h^2)


def test_simulated_approach_conserves_momentum_and_meets_the_fixture(plan):
    """The Robot's forward dynamics (ABA, RK4) under the plan's torque plus a
    joint PD: the free-floating system's momentum stays zero (internal
    torques), and the gripper reaches the fixture."""
    nj = ROBOT.n_joints
    x = plan.x0.copy()
    q, v = x[:ROBOT.nq], x[ROBOT.nq:]
    tp = plan.t_plan
    Kp, Kd = 40.0, 12.0
    H = ROBOT.generalized_inertia(q)
    scale, worst = 0.0, 0.0
    h = 0.004
    n = int(round(TC / h))
    for k in range(n):
        t = k * h
        qr = np.array([np.interp(t, plan.t, plan.q[:, j]) for j in range(nj)])
        qdr = np.array([np.interp(t, plan.t, plan.qd[:, j]) for j in range(nj)])
        ff = np.array([np.interp(t, tp, plan.tau[:, j]) for j in range(nj)])
        e, ed = qr - q[7:], qdr - v[6:]
        tau = ff + H @ (Kp * e + Kd * ed)
        q, v = ROBOT.step(q, v, tau, h)
        if k % 25 == 0:
            lin, ang = ROBOT.momentum(q, v)
            Mq = ROBOT.mass_matrix(q)
            scale = max(scale, float(np.linalg.norm(Mq[:6, 6:] @ v[6:])))
            worst = max(worst, float(np.linalg.norm(np.concatenate([lin, ang]))))
    assert scale > 1.0          # the arm's motion carries momentum that the base cancels
    assert worst < 1e-10 * scale
    p, R, vg, wg = truth_goal(TARGET, TC)
    T = ROBOT.frame_pose(q, "end_effector")
    J = ROBOT.jacobian(q, "end_effector")
    assert np.linalg.norm(T[:3, 3] - p) < 1e-3          # 1.2e-5 m measured
    assert np.linalg.norm(J[:3] @ v - vg) < 1e-3        # 4e-5 m/s


def test_replanning_an_unchanged_prediction_changes_nothing(plan):
    again = plan_approach_3d(ROBOT, Q0, TARGET, Approach3DSettings(t_capture=TC, replan_rate=1.0),
                             STEP)
    assert len(again.replans) == 11
    assert np.abs(again.z - plan.z).max() < 1e-12 and np.abs(again.q - plan.q).max() < 1e-12


def test_replanning_from_the_estimate_beats_the_first_estimate():
    """A noisy sensor and the MEKF: re-planning at 1 Hz from the newest
    estimate ends nearer the true fixture than the plan from the first
    estimate alone, within a few sensor sigmas."""
    sensor = PoseSensor(rate_hz=10.0, noise_pos=0.01, noise_att=math.radians(0.5),
                        latency=0.05, dropout=0.05, seed=3)
    flt = TargetFilter.for_sensor(TARGET, sensor)
    track = flt.run(flt.initial(TARGET.position + [0.03, -0.02, 0.01], TARGET.velocity,
                                TARGET.attitude, TARGET.rate + 0.002,
                                (0.05, 0.02, math.radians(3.0), math.radians(0.5))),
                    sensor.measure(TARGET, TC, seed=11))
    # the first plan: the first estimate after one second of samples
    first = flt.predict(track.at(1.0), 1.0)
    once = plan_approach_3d(ROBOT, Q0, TARGET, Approach3DSettings(TC, replan_rate=0.0), 0.004,
                            predict=lambda t: FixtureMotion.from_estimate(
                                TARGET, HANDLE, flt, first, TC + 1))
    predict = predictor_from_track(TARGET, HANDLE, flt, track, None, TC + 1)
    often = plan_approach_3d(ROBOT, Q0, TARGET, Approach3DSettings(TC, replan_rate=1.0), 0.004,
                             predict=lambda t: predict(max(t, 1.0)))
    assert len(often.replans) == 11
    p = truth_goal(TARGET, TC)[0]

    def miss(pl):
        return float(np.linalg.norm(ROBOT.frame_pose(pl.z[-1], "end_effector")[:3, 3] - p))

    # the last re-plan (t = 10 s, t_c - replan_stop = 11 s) predicts the
    # fixture 2 s ahead: the miss is within that prediction's 3-sigma
    last = flt.predict_fixture(track.at(often.replans[-1]), HANDLE, TC)
    sigma = math.sqrt(float(np.linalg.eigvalsh(last.position_cov)[-1]))
    assert miss(often) < 3.0 * sigma
    assert miss(often) < 0.5 * miss(once)
    print(f"miss: once {miss(once):.4f} m, re-planned {miss(often):.4f} m, sigma {sigma:.4f} m")


def _refusal(cause, **kw):
    tgt = kw.pop("target", TARGET)
    st = Approach3DSettings(**{"t_capture": TC, "replan_rate": 0.0, **kw})
    with pytest.raises(PlanningError) as err:
        plan_approach_3d(ROBOT, kw.pop("q0", Q0), tgt, st, 0.01)
    msg = str(err.value)
    assert err.value.cause == cause and msg.startswith(f"{cause}:") and "\n" not in msg
    return msg


def test_refuses_out_of_reach():
    assert "reaches" in _refusal("reach", target=target(position=[4.5, 0.2, 0.3]))


def test_refuses_a_singular_approach():
    # the fixture nearly at full stretch: the arm straightens on the way
    # (inside the reach bound, which ignores the shoulder's offset)
    _refusal("singular", target=target(position=[3.74, 0.0, 0.2], velocity=[0, 0, 0],
                                       rate=[0.0, 0.0, 0.0], attitude=[0, 0, 0, 1]),
             approach_distance=0.0)


def test_refuses_joint_limits():
    assert "shoulder_pitch" in _refusal(
        "limits", limits=JointLimits(lower=-0.95, upper=[0.1, -0.85, 0.1, 2.0, 0.1, 0.0, 0.1]))


def test_refuses_torque():
    assert "tau_max = 0.1" in _refusal("torque", tau_max=0.1)


def test_refuses_a_path_through_the_target():
    # a 0.6 m cube with its handle on the side away from the servicer's y:
    # the blend from the gripper's start cuts through the cube
    side = Fixture("handle", position=[0.0, 0.35, 0.0], radius=0.015,
                   rotation=Rotation.from_euler("z", 90, degrees=True).as_matrix())
    msg = _refusal("clearance", target=target(position=[2.65, 0.15, 0.2],
                                              inertia=np.eye(3) * 18.0, fixtures=(side,)))
    assert "through" in msg


def test_approach_table_errors_name_the_key():
    assert approach_from_table({"t_capture": 10.0, "replan_rate": 2.0}).replan_rate == 2.0
    with pytest.raises(ScenarioError, match="replan_rate") as err:
        approach_from_table({"t_capture": 10.0, "replan_rate": -1.0})
    assert "\n" not in str(err.value)
    with pytest.raises(ScenarioError, match="t_capture: required"):
        approach_from_table({"replan_rate": 2.0})
