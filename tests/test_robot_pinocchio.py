"""n-DOF dynamics against Pinocchio (``pin``, a test-only dependency).

Random URDF trees of 1 to 12 DOF, serial and branched, with random axes,
origins and inertias, prismatic and fixed joints, on a fixed and on a free
base; Pinocchio reads the same URDF with its own parser.  Compared at random
states: M (CRBA), bias forces, inverse dynamics (RNEA), forward dynamics
(ABA), momentum, frame poses and Jacobians.
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from support.random_urdf import random_urdf  # noqa: E402

from spacearm.models.robot import Robot  # noqa: E402

RTOL = 1e-10
GRAVITY = np.array([0.4, -0.3, -9.81])


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def _pair(text: str, base: str):
    robot = Robot.from_urdf_string(text, base=base, gravity=GRAVITY)
    if base == "free":
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    else:
        model = pin.buildModelFromXML(text)
    model.gravity.linear = GRAVITY
    return robot, model, model.createData()


CASES = [(base, n, branched) for base in ("fixed", "free") for n in (1, 2, 4, 7, 12)
         for branched in (False, True) if not (n == 1 and branched)]


@pytest.mark.parametrize("base,n,branched", CASES)
def test_dynamics_match_pinocchio(base, n, branched):
    rng = np.random.default_rng(1000 * n + 10 * branched + (base == "free"))
    text = random_urdf(rng, n, branched=branched)
    robot, model, data = _pair(text, base)
    names = [model.names[i] for i in range(1, model.njoints)]
    assert tuple(names[1:] if base == "free" else names) == robot.joint_names
    assert (robot.nq, robot.nv) == (model.nq, model.nv)
    for _ in range(5):
        q = pin.randomConfiguration(model, -2 * np.ones(model.nq), 2 * np.ones(model.nq))
        v, a, tau = (rng.normal(size=model.nv) for _ in range(3))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert rel(robot.mass_matrix(q), M) < RTOL
        assert rel(robot.bias_forces(q, v), pin.nonLinearEffects(model, data, q, v)) < RTOL
        assert rel(robot.gravity_forces(q), pin.computeGeneralizedGravity(model, data, q)) < RTOL
        assert rel(robot.inverse_dynamics(q, v, a), pin.rnea(model, data, q, v, a)) < RTOL
        assert rel(robot.forward_dynamics(q, v, tau), pin.aba(model, data, q, v, tau)) < RTOL
        pin.computeCentroidalMomentum(model, data, q, v)
        h = data.hg   # about the centre of mass, world axes
        P, L = robot.momentum(q, v)
        assert rel(P, h.linear) < RTOL
        assert rel(L, h.angular + np.cross(data.com[0], h.linear)) < RTOL


@pytest.mark.parametrize("base", ["fixed", "free"])
def test_frames_and_jacobians_match_pinocchio(base, rng):
    text = random_urdf(rng, 6, branched=True)
    robot, model, data = _pair(text, base)
    q = pin.randomConfiguration(model, -2 * np.ones(model.nq), 2 * np.ones(model.nq))
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    for link in robot.link_names:
        fid = model.getFrameId(link)
        T = data.oMf[fid]
        assert rel(robot.frame_pose(q, link)[:3, :3], T.rotation) < RTOL
        assert rel(robot.frame_pose(q, link)[:3, 3], T.translation) < RTOL
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        assert rel(robot.jacobian(q, link), J) < RTOL
    # a point on the last link: its Jacobian is the frame's, shifted
    link = robot.link_names[-1]
    point = rng.normal(size=3)
    T = robot.frame_pose(q, link)
    J0 = robot.jacobian(q, link)
    r = T[:3, :3] @ point
    shift = np.array([[0, r[2], -r[1]], [-r[2], 0, r[0]], [r[1], -r[0], 0]])  # -[r]x
    assert rel(robot.jacobian(q, link, point)[:3], J0[:3] + shift @ J0[3:]) < RTOL
