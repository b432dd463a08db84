"""Residual reinforcement learning over computed torque control.

PPO (stable-baselines3) learns a residual joint torque added to CTC's on
``paper-uncertain`` (link 2 30 % heavier than CTC's model believes, a sine
disturbance), through ``spacearm/Tracking-v0``.  The policy acts every 10 ms
(``periods_per_step=100`` control periods of 0.1 ms, CTC itself running at
every period); its unit action is 5 N m per joint.  Then it prints the
tracking RMSE over one 10 s episode of CTC alone, CTC with the learned
residual, and NSMCTC (the paper's controller).

Install and run (a few minutes on 2 cores; not run in CI)::

    pip install ".[rl]"
    python examples/residual_rl.py [--minutes 4]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import spacearm  # noqa: F401  (registers spacearm/Tracking-v0)
from spacearm.metrics import evaluate
from spacearm.scenarios import run

SCENARIO = "paper-uncertain"
ENV = dict(scenario=SCENARIO, base_controller="ctc", periods_per_step=100, tau_max=5.0,
           error_weight=1e4, rate_weight=10.0, effort_weight=0.1)


class Deadline(BaseCallback):
    """Stop training after a wall-clock budget."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.end = time.monotonic() + seconds

    def _on_step(self) -> bool:
        return time.monotonic() < self.end


def episode_rmse(policy=None, base: str = "ctc", norm: VecNormalize | None = None) -> np.ndarray:
    """Per-joint RMSE [rad] of one deterministic episode (sampled every step)."""
    env = gym.make("spacearm/Tracking-v0", **{**ENV, "base_controller": base})
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        if policy is None:
            a = np.zeros(env.action_space.shape)
        else:
            o = norm.normalize_obs(obs[None]) if norm is not None else obs[None]
            a = policy.predict(o, deterministic=True)[0][0]
        obs, _, term, trunc, info = env.step(a)
        done = term or trunc
    if info["status"] != "completed":
        print(f"  ({base}{' + policy' if policy else ''}: the episode ended in {info['status']})")
    return info["rmse"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=4.0, help="training budget")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)

    venv = VecNormalize(make_vec_env("spacearm/Tracking-v0", n_envs=4, seed=args.seed,
                                     env_kwargs=ENV), gamma=0.99)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=256, learning_rate=3e-4,
                gamma=0.99, gae_lambda=0.95, ent_coef=0.0, clip_range=0.2,
                policy_kwargs=dict(net_arch=[64, 64], log_std_init=-1.0),
                seed=args.seed, verbose=0, device="cpu")
    t0 = time.monotonic()
    model.learn(total_timesteps=10**8, callback=Deadline(60.0 * args.minutes))
    trained = model.num_timesteps
    venv.training = False
    print(f"PPO: {trained} steps ({trained * 0.01:.0f} s of simulated time) "
          f"in {time.monotonic() - t0:.0f} s")

    ctc = episode_rmse()
    res = episode_rmse(model, norm=venv)
    nsm = episode_rmse(base="nsmctc")
    sc_ctc = evaluate(run(SCENARIO, "ctc"))["rmse"]
    sc_nsm = evaluate(run(SCENARIO, "nsmctc"))["rmse"]
    deg = np.degrees
    print(f"RMSE over one 10 s episode of {SCENARIO} (joint 1, joint 2) [deg], every 10 ms:")
    print(f"  CTC alone:              {deg(ctc[0]):.4f}, {deg(ctc[1]):.4f}"
          f"   (spacearm simulate, every 0.1 ms: {deg(sc_ctc[0]):.4f}, {deg(sc_ctc[1]):.4f})")
    print(f"  CTC + residual policy:  {deg(res[0]):.4f}, {deg(res[1]):.4f}")
    print(f"  NSMCTC:                 {deg(nsm[0]):.4f}, {deg(nsm[1]):.4f}"
          f"   (spacearm simulate, every 0.1 ms: {deg(sc_nsm[0]):.4f}, {deg(sc_nsm[1]):.4f})")


if __name__ == "__main__":
    main()
