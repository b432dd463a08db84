"""Tutorial: a residual over CTC for reinforcement learning (Gymnasium).

``spacearm/Tracking-v0`` with ``base_controller="ctc"``: the action is a
torque added to computed torque's, every ``periods_per_step`` control
periods.  This script flies one short episode with no residual and one with
a hand-written one (a PD term on the observed error), to show the loop a
learning agent runs; ``examples/residual_rl.py`` trains PPO on it
(``pip install ".[rl]"``).

Run: ``python examples/tutorials/rl_residual.py`` (needs ``pip install ".[gym]"``)
"""

import gymnasium as gym
import numpy as np

import spacearm  # noqa: F401  (registers the environments)


def episode(policy) -> dict:
    env = gym.make("spacearm/Tracking-v0", scenario="paper-uncertain", base_controller="ctc",
                   periods_per_step=50, t_final=1.0)       # a residual every 5 ms, 1 s episode
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, env.action_space))
        done = terminated or truncated
    env.close()
    return info


def zero(obs, space):
    return np.zeros(space.shape, dtype=space.dtype)


def pd_residual(obs, space):
    # the first observations are the tracking error and its rate (docs/envs.md)
    n = space.shape[0]
    e, de = obs[:n], obs[n:2 * n]
    return np.clip(-20.0 * e - 2.0 * de, space.low, space.high).astype(space.dtype)


for name, policy in (("CTC alone", zero), ("CTC + PD residual", pd_residual)):
    info = episode(policy)
    print(f"{name:18s} status {info['status']}, RMSE [rad] {np.round(info['rmse'], 5)}")
