"""The n-DOF path against independent references.

* The paper's two-link arm written as a URDF reproduces the sympy-derived
  ``FixedBaseArm`` (base fixed, gravity -9.8 y) and ``FreeFloatingArm``
  (base planar) to 1e-12.
* On a planar base, random trees agree with MuJoCo (slide x, slide y,
  hinge z under the root body), which reads its own MJCF of the same numbers.
* Physics invariants: M symmetric positive definite, energy = 1/2 v^T M v,
  the generalized Jacobian J* gives the end-effector velocity of a
  zero-momentum motion (checked by finite differences of the pose).
"""

from __future__ import annotations

import numpy as np
import pytest
from support.random_urdf import random_tree, to_mjcf, to_urdf

from spacearm.models import ArmParams, BaseParams, FixedBaseArm, FreeFloatingArm
from spacearm.models.robot import Robot

TOL = 1e-12


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.fixture(scope="module")
def paper_fixed():
    return Robot.packaged("paper_2link", base="fixed", gravity=(0.0, -9.8, 0.0))


@pytest.fixture(scope="module")
def paper_planar():
    return Robot.packaged("paper_2link", base="planar")


def test_paper_urdf_is_fixed_base_arm(paper_fixed, rng):
    arm = FixedBaseArm(ArmParams()).closed_form
    for _ in range(50):
        q, qd, tau = rng.uniform(-3, 3, 2), rng.normal(size=2), rng.normal(size=2) * 10
        assert rel(paper_fixed.mass_matrix(q), arm.mass_matrix(q)) < TOL
        assert rel(paper_fixed.bias_forces(q, qd),
                   arm.coriolis_matrix(q, qd) @ qd + arm.gravity(q)) < TOL
        assert rel(paper_fixed.gravity_forces(q), arm.gravity(q)) < TOL
        assert rel(paper_fixed.forward_dynamics(q, qd, tau),
                   arm.forward_dynamics(q, qd, tau)) < TOL
        # the URDF's joint 1 sits 0.5 m from the base origin (the mount of the free base)
        assert rel(paper_fixed.frame_pose(q, "end_effector")[:2, 3],
                   arm.end_effector(q) + (0.5, 0.0)) < TOL
        ke, pe = paper_fixed.energy(q, qd)
        assert abs(ke + pe - arm.energy(q, qd)) < TOL * max(1.0, abs(arm.energy(q, qd)))


def test_paper_urdf_is_free_floating_arm(paper_planar, rng):
    ff = FreeFloatingArm(ArmParams(g=0.0), BaseParams()).closed_form
    for _ in range(50):
        x, xd = rng.uniform(-2, 2, 5), rng.normal(size=5)
        tau = rng.normal(size=2) * 5
        assert rel(paper_planar.mass_matrix(x), ff.mass_matrix(x)) < TOL
        assert rel(paper_planar.bias_forces(x, xd), ff.coriolis_matrix(x, xd) @ xd) < TOL
        assert rel(paper_planar.forward_dynamics(x, xd, tau),
                   ff.forward_dynamics(x, xd, tau)) < TOL
        assert rel(paper_planar.generalized_inertia(x), ff.generalized_inertia(x[3:])) < TOL
        assert rel(paper_planar.generalized_jacobian(x, "end_effector")[:2],
                   ff.generalized_jacobian(x)) < TOL
        P, L = paper_planar.momentum(x, xd)
        P2, Lc = ff.momentum(x, xd)   # FreeFloatingArm: about the system's centre of mass
        com = paper_planar.center_of_mass(x)
        assert rel(P[:2], P2) < TOL and abs(P[2]) < TOL
        assert abs(L[2] - (Lc + com[0] * P2[1] - com[1] * P2[0])) < TOL * max(1, abs(L[2]))
        H, c = paper_planar.generalized_dynamics(x, xd[3:])
        assert rel(c, ff.generalized_coriolis(x[3:], xd[3:]) @ xd[3:]) < TOL


mujoco = pytest.importorskip("mujoco")


def _mj_full_mass(model, data):
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M) if _mj4() else mujoco.mj_fullM(model, M, data.qM)
    return M


def _mj4() -> bool:
    return int(mujoco.__version__.split(".")[0]) >= 4


@pytest.mark.parametrize("n,branched", [(1, False), (3, False), (5, True), (8, True)])
def test_planar_base_matches_mujoco(n, branched):
    rng = np.random.default_rng(77 + n)
    root = random_tree(rng, n, branched=branched, prismatic=True)
    gravity = (0.0, 0.0, 0.0)
    robot = Robot.from_urdf_string(to_urdf(root), base="planar", gravity=gravity)
    model = mujoco.MjModel.from_xml_string(to_mjcf(root, "planar", gravity))
    data = mujoco.MjData(model)
    assert model.nv == robot.nv
    for _ in range(5):
        q = rng.uniform(-2, 2, robot.nv)
        v = rng.normal(size=robot.nv)
        tau = rng.normal(size=robot.nv)
        data.qpos[:] = q
        data.qvel[:] = v
        data.qfrc_applied[:] = tau
        mujoco.mj_forward(model, data)
        assert rel(robot.mass_matrix(q), _mj_full_mass(model, data)) < 1e-10
        assert rel(robot.bias_forces(q, v), data.qfrc_bias) < 1e-10
        assert rel(robot.forward_dynamics(q, v, tau), data.qacc) < 1e-9


@pytest.mark.parametrize("name,base", [("servicer_7dof", "free"), ("dual_arm_servicer", "free"),
                                       ("planar_3link", "planar"), ("servicer_7dof", "fixed")])
def test_invariants_of_packaged_robots(name, base, rng):
    robot = Robot.packaged(name, base=base)
    for _ in range(5):
        q = robot.neutral()
        q[robot.nq - robot.n_joints:] = rng.uniform(-1.5, 1.5, robot.n_joints)
        if base == "free":
            w = rng.normal(size=4)
            q[3:7] = w / np.linalg.norm(w)
        v = rng.normal(size=robot.nv)
        M = robot.mass_matrix(q)
        assert np.allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M)[0] > 0
        ke, _ = robot.energy(q, v)
        assert abs(ke - 0.5 * v @ M @ v) < 1e-10 * max(1.0, ke)
        # ABA inverts RNEA
        a = robot.forward_dynamics(q, v, tau := rng.normal(size=robot.nv))
        assert rel(robot.inverse_dynamics(q, v, a), tau) < 1e-10


def test_generalized_jacobian_predicts_the_end_effector_velocity(rng):
    """Move the joints at zero momentum; the end effector moves at J* qd
    (finite differences of its pose along the free-floating motion)."""
    robot = Robot.packaged("servicer_7dof", base="free")
    q = robot.neutral()
    q[7:] = rng.uniform(-1, 1, 7)
    qd = rng.normal(size=7) * 0.3
    v = robot.zero_momentum_velocity(q, qd)
    P, L = robot.momentum(q, v)
    assert np.max(np.abs(np.concatenate([P, L]))) < 1e-12
    h = 1e-6
    qa, _ = robot.step(q, v, np.zeros(robot.nv), h)
    qb, _ = robot.step(q, v, np.zeros(robot.nv), -h)
    vel = (robot.frame_pose(qa, "end_effector")[:3, 3]
           - robot.frame_pose(qb, "end_effector")[:3, 3]) / (2 * h)
    Js = robot.generalized_jacobian(q, "end_effector")
    assert rel(vel, Js[:3] @ qd) < 1e-7
    # with a momentum, the drift term carries the rest of the velocity
    vb = rng.normal(size=6) * 0.1
    v2 = np.concatenate([vb, qd])
    P, L = robot.momentum(q, v2)
    Js2, drift = robot.generalized_jacobian(q, "end_effector", momentum=np.concatenate([P, L]))
    J = robot.jacobian(q, "end_effector")
    assert rel(Js2 @ qd + drift, J @ v2) < 1e-10
    assert rel(robot.base_velocity(q, qd, np.concatenate([P, L])), vb) < 1e-10


def test_model_torque_is_the_closed_form_model(paper_fixed, paper_planar, rng):
    """M a + C vr + G with the Christoffel C: the fixed-base model, and the
    generalized inertia H*, C* of the free-floating arm (sympy-derived)."""
    arm = FixedBaseArm(ArmParams()).closed_form
    ff = FreeFloatingArm(ArmParams(g=0.0), BaseParams()).closed_form
    for _ in range(20):
        q, qd, a, vr = (rng.normal(size=2) for _ in range(4))
        ref = arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, qd) @ vr + arm.gravity(q)
        assert rel(paper_fixed.model_torque(q, qd, a, vr), ref) < TOL
        ref = ff.generalized_inertia(q) @ a + ff.generalized_coriolis(q, qd) @ vr
        assert rel(paper_planar.model_torque(q, qd, a, vr), ref) < 1e-11


def test_model_torque_of_a_free_base_is_its_reduced_dynamics(rng):
    """With vr = qd the floating model torque is H* a + c* of
    generalized_dynamics; and C* is the Christoffel matrix of H*
    (skew-symmetry of dH*/dt - 2 C*, by finite differences of H*)."""
    robot = Robot.packaged("servicer_7dof", base="free")
    q, qd, a = rng.uniform(-1, 1, 7), rng.normal(size=7), rng.normal(size=7)
    qfull = robot.neutral()
    qfull[7:] = q
    H, c = robot.generalized_dynamics(qfull, qd)
    assert rel(robot.model_torque(q, qd, a), H @ a + c) < 1e-10
    n = 7
    C = np.column_stack([robot.model_torque(q, qd, np.zeros(n), np.eye(n)[k])
                         for k in range(n)])
    h = 1e-6
    qa, qb = qfull.copy(), qfull.copy()
    qa[7:] += h * qd
    qb[7:] -= h * qd
    Hdot = (robot.generalized_inertia(qa) - robot.generalized_inertia(qb)) / (2 * h)
    S = Hdot - 2 * C
    assert np.max(np.abs(S + S.T)) < 1e-6 * np.max(np.abs(Hdot))
