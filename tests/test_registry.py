"""The registry: a controller added from its own file, with one register call,
runs through simulate, simulate_batch and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from support.toy_pid import PID

import spacearm as sa
from spacearm.cli import main
from spacearm.controllers import CONTROLLERS
from spacearm.controllers.registry import code_of, register
from spacearm.validation import SpacearmError


def test_registered_everywhere():
    assert CONTROLLERS["pid"] is PID
    assert code_of(PID) == list(CONTROLLERS).index("pid")
    assert list(CONTROLLERS)[:4] == ["pd", "ctc", "smc", "nsmctc"]


def test_pid_removes_the_gravity_offset_that_pd_leaves():
    """Holding a set-point against gravity: PD settles with e = -G/Kp, the
    integral term drives the error to zero (and the state is the sum of the
    sampled errors times Ts)."""
    arm = sa.FixedBaseArm()
    ref = sa.SetPoint(q=(0.3, -0.4))
    ts = 1e-3
    pd = sa.simulate(arm, sa.PD(model=arm, kp=100.0, kd=20.0), ref, 20.0)
    pid = sa.simulate(arm, PID(model=arm, kp=100.0, ki=50.0, kd=20.0), ref, 20.0)
    assert pid.success and pd.success
    g = arm.gravity_forces(pd.q[-1])        # Kp e = -G at the position PD settles at
    assert np.allclose(pd.e[-1], -g / 100.0, rtol=1e-3)
    assert np.max(np.abs(pid.e[-1])) < 1e-4
    # the state: z = Ts * sum of the errors of the applied samples (the last is not applied)
    z = ts * np.sum(pid.e[:-1], axis=0)
    assert np.allclose(pid.controller_state, z, rtol=1e-9, atol=1e-12)


def test_pid_in_a_batch_equals_single_runs():
    arm = sa.FixedBaseArm()
    ref = sa.Sine.paper()
    ctrls = [PID(model=arm, ki=k) for k in (0.0, 10.0, 80.0)]
    batch = sa.simulate_batch(arm, ctrls, ref, 2.0)
    for c, b in zip(ctrls, batch):
        one = sa.simulate(arm, c, ref, 2.0)
        assert np.array_equal(one.q, b.q) and np.array_equal(one.tau, b.tau)


def test_pid_from_the_cli(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", "--controller", "pid", "--t-final", "2", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == "pid" and len(metrics["rmse"]) == 2


def test_register_checks_its_input():
    with pytest.raises(SpacearmError, match="expected a Controller subclass"):
        register("bad", int)
    with pytest.raises(SpacearmError, match="taken by"):
        register("pd", PID)
