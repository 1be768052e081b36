"""Sampled-policy evaluation is seeded: the same seed gives the same episodes, and the caller's
random stream is left untouched. The duration cap travels in the action config."""

from __future__ import annotations

import torch

from afst_rl.episodes import run_episodes
from afst_rl.modules import NetworkSpec, make_actor
from afst_rl.training.factory import ActionConfig, make_env

SPEC = NetworkSpec(channels=(4, 8, 8), hidden=32, goal_hidden=16)


def _outcomes(summary):
    return [(r.arrived, r.collided, r.decisions, round(r.sim_time, 6)) for r in summary.records]


def test_sampled_evaluation_is_seeded_and_leaves_the_global_stream():
    torch.manual_seed(0)
    actor = make_actor(2, SPEC, init_log_std=0.0, init_loc=[0.6, 0.0])

    def run(seed):
        env = make_env("sparse", num_envs=4, seed=10_000, track_return=False)
        return _outcomes(run_episodes(env, actor, 8, deterministic=False, sample_seed=seed))

    torch.manual_seed(123)
    before = torch.rand(3)
    torch.manual_seed(123)
    first = run(5)
    assert torch.equal(torch.rand(3), before)  # fork_rng: the global stream is unchanged
    assert run(5) == first
    assert run(6) != first  # another seed, other noise, other episodes


def test_duration_cap_reaches_the_env():
    env = make_env("sparse", num_envs=2, action=ActionConfig(duration_cap=8.0))
    assert env.base_env.max_duration == 8.0
    assert make_env("sparse", num_envs=2).base_env.max_duration == 4.0
