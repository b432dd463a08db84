"""The closed loop through the n-DOF (tree) path.

* Every run of today's ``paper``, ``paper-uncertain`` and ``free-floating``
  scenarios, under each controller, comes out of the tree path (the arm
  written as a URDF, the O(n) algorithms, the manifold RK4) equal to the
  closed-form (sympy) path to 1e-9.
* A 7-DOF arm on a free-flying base tracks a sine per joint under CTC and
  NSMCTC, and its momentum stays zero (nothing external acts).
* Gains of the wrong length fail with an error that names them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import spacearm as sa
from spacearm.models.robot import Robot
from spacearm.scenarios import load_scenario, run
from spacearm.validation import SpacearmError


def _tree_twin(model):
    """The same two-link robot on the planar tree algorithms (not its closed form)."""
    return model.using("planar tree")


def _close(a, b, tol=1e-9):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b))) <= tol * max(1.0, float(np.max(np.abs(b))))


@pytest.mark.parametrize("scenario", ["paper", "paper-uncertain", "free-floating"])
@pytest.mark.parametrize("name", ["pd", "ctc", "smc", "nsmctc"])
def test_tree_path_reproduces_the_closed_form_runs(scenario, name):
    sc = load_scenario(scenario)
    closed = run(sc, name)
    ctrl = dataclasses.replace(sc.controller(name), model=_tree_twin(sc.model))
    plant = _tree_twin(sc.plant)
    tree = run(dataclasses.replace(sc, plant=plant), ctrl)
    assert tree.message == closed.message == "completed"
    q_closed, qd_closed = closed.q, closed.qd
    assert _close(tree.q, q_closed) and _close(tree.qd, qd_closed)
    assert _close(tree.tau, closed.tau)
    assert tuple(tree.internals) == tuple(closed.internals) == ctrl.log_names()
    for key in closed.internals:
        a, b = tree.internals[key], closed.internals[key]
        assert np.array_equal(np.isnan(a), np.isnan(b))
        assert _close(np.nan_to_num(a), np.nan_to_num(b))
    if scenario == "free-floating":   # the base moves the same way too
        assert _close(tree.x[:, :3], closed.x[:, :3])


@pytest.fixture(scope="module")
def servicer():
    return Robot.packaged("servicer_7dof", base="free")


def _sine7():
    amp = np.radians([20, 15, 25, 30, 20, 15, 10])
    return sa.Sine(offset=tuple(np.radians(10) * np.ones(7)), amplitude=tuple(amp),
                   period=10.0, phase=0.0)


def test_seven_dof_ctc_with_the_exact_model_converges_with_the_sample_time(servicer):
    """CTC holding the exact model of the free flyer (H*, C* at zero momentum)
    cancels its dynamics: what error is left comes from the zero-order hold,
    and halves with the sample time.  Nothing external acts: the momentum
    stays zero while the base recoils."""
    errors = []
    for ts in (1e-3, 5e-4):
        r = sa.simulate(servicer, sa.CTC(model=servicer, kp=25.0, kd=10.0, sample_time=ts),
                        _sine7(), 10.0, dt=ts, start="reference")
        assert r.success, r.message
        assert r.q.shape == (round(10.0 / ts) + 1, 7) and r.tau.shape == r.q.shape
        errors.append(np.max(np.abs(r.e)))
    assert errors[0] < 1e-3
    assert 1.8 < errors[0] / errors[1] < 2.2
    nq = servicer.nq
    P, L = servicer.momentum(r.x[-1, :nq], r.x[-1, nq:])
    assert np.max(np.abs(np.concatenate([P, L]))) < 1e-9
    assert np.max(np.abs(r.x[:, :3])) > 1e-4   # the base recoiled


@pytest.mark.parametrize("name", ["smc", "nsmctc"])
def test_seven_dof_sliding_laws_track_under_a_disturbance(servicer, name):
    """Per-joint gains scaled by the joint-space inertia (the paper's A = 12.5
    suits its 1 kg arm, not a 1 kg wrist of 1e-3 kg m^2: a sampled loop with
    A / H*_ii of 1e4 1/s diverges)."""
    q = servicer.neutral()
    q[7:] = np.radians(10)
    h = np.diag(servicer.generalized_inertia(q))
    A, alpha = tuple(50 * h), tuple(5 * h)
    ctrl = (sa.SMC(model=servicer, lam=20.0, A=A, alpha=alpha) if name == "smc" else
            sa.NSMCTC(model=servicer, slope_max=20.0, A=A, alpha=alpha, w_max=0.01))
    dist = sa.SineDisturbance(amplitude=0.002, omega=1.0, phase=0.0, bias=0.0)
    r = sa.simulate(servicer, ctrl, _sine7(), 10.0, dt=1e-3, disturbance=dist,
                    start="reference")
    assert r.success, r.message
    assert np.max(np.abs(r.e)) < 3e-3
    assert set(r.internals) >= ({"s7", "lam1_7", "tau_sw7"} if name == "nsmctc" else
                                {"s7", "lam7", "tau_sw7"})


def test_gain_lengths_are_checked(servicer):
    with pytest.raises(SpacearmError, match="kp: expected 7 values"):
        sa.CTC(model=servicer, kp=(1.0, 2.0))
    with pytest.raises(SpacearmError, match="A: expected 7 values"):
        sa.SMC(model=servicer, A=(12.5, 15.0))
    with pytest.raises(SpacearmError, match="reference: has 2 joints, the plant 7"):
        sa.simulate(servicer, sa.PD(model=servicer), sa.Sine.paper(), 0.01)
    with pytest.raises(SpacearmError, match="tau_max: expected 7 values"):
        sa.simulate(servicer, sa.PD(model=servicer), sa.SetPoint(q=0.0), 0.01,
                    actuator=sa.Actuator(tau_max=(1.0, 2.0)))
