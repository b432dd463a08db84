"""The 3-vector algorithms of planar trees against the 6-vector ones.

The spatial algorithms are checked against Pinocchio and MuJoCo elsewhere;
here random planar trees (branched, revolute and prismatic joints, joint
origins turned about z, full link inertias with products of inertia and
out-of-plane offsets) must give the same RNEA, CRBA, ABA and joint-space
model torques, and the closed loop must follow the same trajectory.
"""

from __future__ import annotations

import numpy as np
import pytest
from support.random_urdf import random_urdf

import spacearm as sa
from spacearm.models import planar as pl
from spacearm.models import spatial as sp
from spacearm.models.robot import Robot


def rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def _planar(seed, n, branched, base):
    rng = np.random.default_rng(seed)
    text = random_urdf(rng, n, branched=branched, prismatic=True, planar=True)
    return Robot.from_urdf_string(text, base=base, gravity=(0.4, -9.81, 2.0)), rng


@pytest.mark.parametrize("n,branched,base", [(1, False, "fixed"), (4, False, "fixed"),
                                             (6, True, "fixed"), (3, False, "planar"),
                                             (5, True, "planar")])
def test_planar_algorithms_equal_the_spatial_ones(n, branched, base):
    robot, rng = _planar(11 + n, n, branched, base)
    assert robot.moves_in_plane and robot.backend.name == "planar tree"
    topo, body, g = robot.tree.topo, robot.tree.body, robot.gravity
    nv = robot.nv
    W1, W2 = sp.make_workspace(topo.shape[0]), sp.make_workspace(topo.shape[0])
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, nv)
        v, a, tau = rng.normal(size=(3, nv))
        out1, out2 = np.zeros(nv), np.zeros(nv)
        sp.rnea(topo, body, g, q, v, a, W1, out1)
        pl.rnea(topo, body, g, q, v, a, W2, out2)
        assert rel(out2, out1) < 1e-12
        H1, H2 = np.zeros((nv, nv)), np.zeros((nv, nv))
        sp.crba(topo, body, q, W1, H1)
        pl.crba(topo, body, q, W2, H2)
        assert rel(H2, H1) < 1e-12
        sp.aba(topo, body, g, q, v, tau, W1, out1)
        pl.aba(topo, body, g, q, v, tau, W2, out2)
        assert rel(out2, out1) < 1e-10
        # the joint-space model: M a + C vr + G, or H*, C* for the planar base
        nb = robot.n_base
        nj = nv - nb
        qd, aj, vr = rng.normal(size=(3, nj))
        s1, s2 = np.zeros(sp.model_scratch_size(nv)), np.zeros(sp.model_scratch_size(nv))
        m1, m2 = np.zeros(nj), np.zeros(nj)
        sp.model_torque(topo, body, g, nb, (q, qd), (aj, vr), (W1, s1), m1)
        pl.model_torque(topo, body, g, nb, (q, qd), (aj, vr), (W2, s2), m2)
        assert rel(m2, m1) < 1e-10


def test_which_robots_run_on_the_planar_algorithms():
    rng = np.random.default_rng(3)
    spatial = Robot.from_urdf_string(random_urdf(rng, 4), base="fixed")
    assert not spatial.moves_in_plane
    assert spatial.backend.name == "spatial tree"
    # the paper's arm moves in the plane but runs on its own closed form
    paper = sa.FixedBaseArm()
    assert paper.moves_in_plane and paper.backend.name.startswith("two-link closed form")
    assert paper.using("planar tree").backend.name == "planar tree"
    assert Robot.packaged("planar_3link", base="planar").moves_in_plane
    assert not Robot.packaged("servicer_7dof", base="free").moves_in_plane
    # the same arm with one joint turned to move out of the plane
    text = random_urdf(np.random.default_rng(4), 3, prismatic=False, fixed=False, planar=True)
    assert Robot.from_urdf_string(text).moves_in_plane
    tilted = text.replace('<axis xyz="0.0 0.0', '<axis xyz="0.0 1e-3', 1)
    assert not Robot.from_urdf_string(tilted).moves_in_plane


@pytest.mark.parametrize("base", ["fixed", "planar"])
def test_the_closed_loop_is_the_same_on_either_algorithms(base):
    robot, _ = _planar(21, 3, False, base)
    spatial = robot.using("spatial tree")   # force the 6-vector path
    assert robot.backend.name == "planar tree"
    ref = sa.Sine(offset=(0.1, -0.2, 0.3), amplitude=(0.3, 0.2, 0.4), period=2.0)
    a = sa.simulate(robot, sa.CTC(model=robot), ref, 2.0)
    b = sa.simulate(spatial, sa.CTC(model=spatial), ref, 2.0)
    assert a.success and b.success
    assert np.max(np.abs(a.x - b.x)) < 1e-9
