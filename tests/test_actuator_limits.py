"""Torque limits: saturate, or fail the run naming the joint and the time."""

from __future__ import annotations

import numpy as np
import pytest

import spacearm as sa
from spacearm.simulation import kernel
from spacearm.validation import SpacearmError


def test_fail_on_limit_names_joint_and_time():
    arm = sa.FixedBaseArm()
    ctrl = sa.CTC(model=arm)
    free = sa.simulate(arm, ctrl, sa.Sine.paper(), 5.0)
    peak = np.abs(free.tau).max(axis=0)
    lim = (1.5 * peak[0], 0.8 * peak[1])  # only joint 2 exceeds its limit
    first = free.t[np.nonzero(np.abs(free.tau[:, 1]) > lim[1])[0][0]]
    r = sa.simulate(arm, ctrl, sa.Sine.paper(), 5.0,
                    actuator=sa.Actuator(tau_max=lim, on_limit="fail"))
    assert not r.success and r.status == kernel.STATUS_TORQUE_LIMIT and r.joint == 1
    assert r.t_fail == pytest.approx(first)
    assert "joint 2" in r.message and f"{first:.4f}" in r.message
    # up to the failure the run is the unlimited one
    np.testing.assert_allclose(r.q, free.q[: r.t.size], atol=1e-12)
    sat = sa.simulate(arm, ctrl, sa.Sine.paper(), 5.0, actuator=sa.Actuator(tau_max=lim))
    assert sat.success and np.all(np.abs(sat.tau) <= np.array(lim) + 1e-12)


def test_on_limit_is_validated():
    with pytest.raises(SpacearmError, match="on_limit"):
        sa.Actuator(tau_max=1.0, on_limit="explode")
