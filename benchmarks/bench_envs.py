"""Speed of the Gymnasium environments, as ratios measured in one run.

* single environment: the unwrapped ``step`` of ``spacearm/Tracking-v0`` on
  the paper's arm (``paper-uncertain``: one 0.1 ms control period per step)
  against the unwrapped ``step`` of Gymnasium's MuJoCo ``Reacher-v5`` (also a
  two-link arm; frame_skip 2 of 10 ms) in the same process;
* vectorised: environment steps per second of ``TrackingVectorEnv`` at
  N = 1024, on the paper's arm and on the 7-DOF free-flying servicer
  (``Robot.packaged("servicer_7dof", base="free")``, 1 ms per step), and of
  ``CaptureVectorEnv`` (10 ms per step, a residual over CTC).

Run: ``python benchmarks/bench_envs.py`` (needs ``pip install ".[bench-envs]"``
for Reacher-v5); record the figures in ``benchmarks/README.md``.
"""

from __future__ import annotations

import os
import time

# GNU OpenMP's threads spin after a parallel region; on a machine whose cores
# other processes share, the spinning costs more than the work (measured here:
# the paper's arm at N = 1024, 0.8 M steps/s active, 2.0 M passive); set it
# before numba starts its threads
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import gymnasium as gym  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402
from bench_speed import busy_process  # noqa: E402  (a sibling script)

import spacearm as sa  # noqa: E402, F401  (registers the environments)


def per_step(env, steps: int, repeats: int = 5) -> float:
    """Best time of one unwrapped step [s] over ``repeats`` blocks of ``steps``."""
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *env.action_space.shape))
    best = np.inf
    for _ in range(repeats):
        env.reset(seed=0)
        t = time.perf_counter()
        for a in actions:
            env.step(a)
        best = min(best, (time.perf_counter() - t) / steps)
    return best


def vector_rate(env, steps: int, repeats: int = 3) -> tuple[float, float]:
    """Best environment steps per second over ``repeats`` blocks of ``steps``:
    by the wall clock, and per CPU second of this process times the cores used
    (what the cores would give if no other process shared them)."""
    n = env.num_envs
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, env.single_action_space.shape[0]))
    env.reset(seed=0)
    env.step(actions[0])      # compiled, warm
    wall = cpu = 0.0
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        for a in actions:
            env.step(a)
        wall = max(wall, n * steps / (time.perf_counter() - t))
        cpu = max(cpu, n * steps * numba.get_num_threads() / (time.process_time() - c))
    return wall, cpu


def contention(steps: int = 300) -> dict:
    """Tracking-v0 x 1024 on the paper's arm: quiet, beside one busy process,
    and beside it on one thread (``numba.set_num_threads(1)``)."""
    env = gym.make_vec("spacearm/Tracking-v0", num_envs=1024,
                       vectorization_mode="vector_entry_point", scenario="paper-uncertain")
    most = numba.get_num_threads()
    out = {"quiet": vector_rate(env, steps)[0]}
    with busy_process():
        out["busy"] = vector_rate(env, steps)[0]
        numba.set_num_threads(1)
        try:
            out["busy, one thread"] = vector_rate(env, steps)[0]
        finally:
            numba.set_num_threads(most)
    return out


def main() -> None:
    print(f"numba threads: {numba.get_num_threads()}, cores: {os.cpu_count()}")
    ours = gym.make("spacearm/Tracking-v0", scenario="paper-uncertain", t_final=10.0).unwrapped
    ours.reset(seed=0)
    ours.step(np.zeros(2))    # compiled, warm
    reacher = gym.make("Reacher-v5").unwrapped
    t_ours = per_step(ours, 20000)
    t_reacher = per_step(reacher, 20000)
    print(f"single env step: Tracking-v0 (paper's arm) {t_ours * 1e6:.2f} us, "
          f"Reacher-v5 {t_reacher * 1e6:.2f} us: {t_reacher / t_ours:.2f}x faster "
          "(target >= 2x)")

    N = 1024
    paper = gym.make_vec("spacearm/Tracking-v0", num_envs=N,
                         vectorization_mode="vector_entry_point", scenario="paper-uncertain")
    r_paper, c_paper = vector_rate(paper, 300)
    print(f"vector env, paper's arm, N = {N}: {r_paper / 1e6:.2f} M steps/s "
          f"({c_paper / 1e6:.2f} M per CPU second x {numba.get_num_threads()}) (target >= 1 M)")
    robot = sa.Robot.packaged("servicer_7dof", base="free")
    servicer = gym.make_vec("spacearm/Tracking-v0", num_envs=N,
                            vectorization_mode="vector_entry_point", robot=robot)
    r_serv, c_serv = vector_rate(servicer, 30)
    print(f"vector env, 7-DOF free-flying servicer, N = {N}: {r_serv / 1e3:.0f} k steps/s "
          f"({c_serv / 1e3:.0f} k per CPU second x {numba.get_num_threads()}) (target >= 100 k)")
    capture = gym.make_vec("spacearm/Capture-v0", num_envs=N,
                           vectorization_mode="vector_entry_point", base_controller="ctc")
    r_cap, c_cap = vector_rate(capture, 30)
    print(f"vector env, Capture-v0 (CTC + residual), N = {N}: {r_cap / 1e3:.0f} k steps/s "
          f"({c_cap / 1e3:.0f} k per CPU second x {numba.get_num_threads()})")
    print(f"load average while measuring: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    rates = contention()
    print("Tracking-v0 x 1024, paper's arm, a shared machine [M steps/s]:")
    for name, r in rates.items():
        print(f"  {name:<18} {r / 1e6:6.2f}  ({r / rates['quiet']:.0%} of quiet)")


if __name__ == "__main__":
    main()
