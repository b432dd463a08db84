"""The free-flying base integrated on its manifold (RK4 on the chart of SO(3)).

20 s of random joint torques on the 7-DOF servicer (base free, no gravity):
nothing external acts, so linear and angular momentum are conserved, and the
energy changes by exactly the work of the torques (held constant over each
10 ms, so the work of one hold is tau . (q(t+T) - q(t))).  The torques are
random accelerations times the joint-space inertia, with a joint-space PD
term that keeps the motion bounded (joint rates up to about 4 rad/s); the PD
term is internal too.  Step: 0.5 ms.
"""

from __future__ import annotations

import numpy as np
import pytest

from spacearm.models.robot import Robot

HOLD = 0.01   # [s] torque hold


@pytest.fixture(scope="module")
def servicer():
    return Robot.packaged("servicer_7dof", base="free")


def _run(robot, dt, t_final=20.0, seed=5):
    rng = np.random.default_rng(3)
    q = robot.neutral()
    q[7:] = rng.uniform(-1, 1, 7)
    w = rng.normal(size=4)
    q[3:7] = w / np.linalg.norm(w)
    v = np.concatenate([rng.normal(size=6) * 0.05, rng.normal(size=7) * 0.2])
    scale = np.diag(robot.generalized_inertia(q))
    trng = np.random.default_rng(seed)
    h0 = np.concatenate(robot.momentum(q, v))
    e0 = sum(robot.energy(q, v))
    work, e_max, quat_err = 0.0, e0, 0.0
    n_sub = int(round(HOLD / dt))
    for _ in range(int(round(t_final / HOLD))):
        tau = scale * (trng.normal(size=7) - 2.0 * q[7:] - 2.0 * v[6:])
        qn, v = robot.step(q, v, tau, dt, n_sub)
        work += tau @ (qn[7:] - q[7:])
        q = qn
        e_max = max(e_max, sum(robot.energy(q, v)))
        quat_err = max(quat_err, abs(np.linalg.norm(q[3:7]) - 1.0))
    h = np.concatenate(robot.momentum(q, v))
    return (np.linalg.norm(h - h0) / np.linalg.norm(h0),
            abs(sum(robot.energy(q, v)) - e0 - work) / e_max, quat_err)


def test_momentum_and_energy_over_20_s(servicer):
    mom, energy, quat = _run(servicer, 5e-4)
    assert mom <= 1e-10
    assert energy <= 1e-9
    assert quat <= 1e-14   # unit by construction (exponential map)


def test_fourth_order(servicer):
    """Halving the step divides the momentum error by about 2^4."""
    coarse = _run(servicer, 2e-3, t_final=5.0)[0]
    fine = _run(servicer, 1e-3, t_final=5.0)[0]
    order = np.log2(coarse / fine)
    assert 3.6 < order < 4.6
