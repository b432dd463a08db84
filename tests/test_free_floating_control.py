"""Every controller runs on the free-floating plant with its own model of it:
the generalized inertia matrix (GIM) or the fixed-base arm (recoil ignored)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from spacearm.metrics import evaluate
from spacearm.scenarios import SCENARIOS, build_scenario, run


def _scenario(controller_model: str):
    raw = tomllib.loads(SCENARIOS["free-floating"].read_text())
    raw["plant"]["controller_model"] = controller_model
    raw["scenario"]["t_final"] = 10.0
    return build_scenario(raw, f"free-floating ({controller_model})")


@pytest.mark.parametrize("name", ["smc", "nsmctc"])
def test_gim_model_tracks_better_than_fixed_base_model(name):
    gim = evaluate(run(_scenario("gim"), name))
    fixed = evaluate(run(_scenario("fixed"), name))
    assert gim["success"] and fixed["success"]
    assert max(gim["rmse"]) < max(fixed["rmse"])


def test_momentum_is_conserved_under_closed_loop_control():
    sc = _scenario("gim")
    r = run(sc, "nsmctc")
    p0, l0 = sc.plant.momentum(r.x[0, :5], r.x[0, 5:])
    scale = max(np.abs(sc.plant.mass_matrix(r.x[0, :5]) @ r.x[0, 5:]).max(), 1e-3)
    for k in range(0, r.t.size, 500):
        p, ang = sc.plant.momentum(r.x[k, :5], r.x[k, 5:])
        assert np.all(np.abs(p - p0) <= 1e-9 * max(scale, 1.0))
        assert np.all(np.abs(ang - l0) <= 1e-9 * max(scale, 1.0))
    # the base recoils: its attitude moves while the arm swings
    assert np.ptp(r.x[:, 2]) > 1e-3
