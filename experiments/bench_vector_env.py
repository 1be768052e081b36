"""Steps/s of the native vector env against gymnasium's SyncVectorEnv over N single envs.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_vector_env.py --num-envs 64 --seconds 10

Both envs get the same actions (untrained-AFST-like: raw ~ N(0.3, 0.5) through the TP-space
transform, as afst-bench uses) and autoreset as gymnasium does (next step). "steps/s" counts
robot steps (one robot, one decision), autoresets included.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch

import afst_rl.envs  # noqa: F401  (registers afst_rl/Navigation-v0)
from afst_rl.envs import GYM_ID
from afst_rl.transforms import tp_to_base


def steps_per_second(env: gym.vector.VectorEnv, seconds: float, seed: int = 0) -> float:
    """Robot steps per wall second of ``env`` over about ``seconds``, after 3 warm-up steps."""
    n = env.num_envs
    gen = torch.Generator().manual_seed(seed)

    def actions() -> np.ndarray:
        return tp_to_base(0.3 + 0.5 * torch.randn(n, 2, generator=gen)).numpy()

    env.reset(seed=seed)
    for _ in range(3):
        env.step(actions())
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(actions())
        steps += 1
    return steps * n / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--seconds", type=float, default=10.0, help="wall time per env [s]")
    p.add_argument("--scenario", default="sparse")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    native = gym.make_vec(GYM_ID, num_envs=a.num_envs, scenario=a.scenario)
    sync = gym.make_vec(GYM_ID, num_envs=a.num_envs, vectorization_mode="sync", scenario=a.scenario)
    rates = {}
    for name, env in (("native NavigationVectorEnv", native), ("SyncVectorEnv", sync)):
        rates[name] = steps_per_second(env, a.seconds)
        print(f"{name:28s} N={a.num_envs}: {rates[name]:9.0f} steps/s")
        env.close()
    speedup = rates["native NavigationVectorEnv"] / rates["SyncVectorEnv"]
    print(f"speed-up: {speedup:.1f}x ({a.scenario}, {a.threads} torch thread(s))")


if __name__ == "__main__":
    main()
