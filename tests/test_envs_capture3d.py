"""``spacearm/Capture3D-v0`` (envs/capture3d.py): the 3-D grasp through
contact on the mission's compiled step, single and vectorised.

Checked: a zero residual over the mission's approach law closes the jaws at
the very time ``fly_capture_3d``'s grasp does (the same compiled step); the
momentum of servicer, arm and target stays constant through random
residual torques (they are internal) to 1e-10 relative; a vector
environment's environment i runs bitwise the single environment seeded
with ``seed + i``; the episode's ends carry their reason. Gymnasium's
``check_env`` runs over every registered environment in tests/test_envs.py.
"""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import spacearm  # noqa: E402, F401  (registers the environments)
from spacearm.envs.capture3d import OBS_NAMES, Capture3DEnv, _flown  # noqa: E402

NOMINAL = dict(position_spread=0.0, rate_spread=0.0)


def test_zero_residual_closes_when_the_mission_does():
    from spacearm.mission.capture3d import fly_capture_3d

    env = gym.make("spacearm/Capture3D-v0", **NOMINAL)
    obs, info = env.reset(seed=0)
    assert obs.shape == (len(OBS_NAMES),) and not info["is_success"]
    for _ in range(env.unwrapped.task.max_steps):
        obs, r, term, trunc, info = env.step(np.zeros(7))
        if term or trunc:
            break
    assert term and info["is_success"] and info["failure"] == ""
    sc = _flown("capture-3d")[0]
    run = fly_capture_3d(sc, hold=0.6)
    assert info["t"] == pytest.approx(run.grasp.t_closure, abs=1e-9)
    assert r > env.unwrapped.task.success_bonus - 1.0


def test_momentum_is_constant_under_random_residuals():
    env = Capture3DEnv(residual_fraction=0.2)
    _, info = env.reset(seed=3)
    P0 = info["momentum"]
    rng = np.random.default_rng(0)
    drift = 0.0
    for _ in range(30):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 7))
        drift = max(drift, np.abs(info["momentum"] - P0).max())
        if term or trunc:
            break
    assert drift < 1e-10 * np.linalg.norm(P0)


def test_vector_environment_equals_single_environments_bitwise():
    N, steps = 3, 12
    kw = dict(residual_fraction=0.1, episode_time=0.05)       # 5 steps, then autoreset
    venv = gym.make_vec("spacearm/Capture3D-v0", num_envs=N,
                        vectorization_mode="vector_entry_point", **kw)
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, N, 7))
    obs, _ = venv.reset(seed=10)
    O, E = [obs], []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        O.append(obs)
        E.append(term | trunc)
    E = np.array(E)
    assert E.any(axis=0).all()                      # every environment's episode ended
    for i in range(N):
        env = Capture3DEnv(**kw)
        o, _ = env.reset(seed=10 + i)
        np.testing.assert_array_equal(o, O[0][i])
        for k, a in enumerate(actions):
            o, _, term, trunc, _ = env.step(a[i])
            np.testing.assert_array_equal(o, O[k + 1][i])
            assert (term or trunc) == E[k, i]
            if term or trunc:
                break


def test_truncation_is_a_miss_and_bad_arguments_name_themselves():
    env = Capture3DEnv(residual=False, episode_time=0.02, **NOMINAL)
    env.reset(seed=0)
    for _ in range(2):
        _, _, term, trunc, info = env.step(np.zeros(7))
    assert trunc and not term and info["failure"] == "missed" and not info["is_success"]
    for kw, name in ((dict(residual_fraction=0.0), "residual_fraction"),
                     (dict(steps_per_action=0), "steps_per_action"),
                     (dict(scenario="capture"), "scenario")):
        with pytest.raises(ValueError, match=name):
            Capture3DEnv(**kw)
    with pytest.raises(ValueError, match="action"):
        env.reset(seed=0)
        env.step(np.zeros(3))
