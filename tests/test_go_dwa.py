"""GO-DWA: sub-goal parametrisation and the sub-goal SMDP over DWA."""

import math
import time

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from afst_rl import keys
from afst_rl.baselines.dwa import DWAConfig
from afst_rl.baselines.go_dwa import (
    make_go_dwa_env,
    subgoal_from_raw,
    to_robot_frame,
    to_world_frame,
)
from afst_rl.training.factory import ActionConfig, make_env

FAST_DWA = DWAConfig(v_samples=3, w_samples=5)


def test_subgoal_from_raw_closed_form():
    raw = torch.tensor([[0.0, 0.0], [2.0, -1.0], [-3.0, 0.5]])
    out = subgoal_from_raw(raw, max_radius=2.5)
    for (a, b), (x, y) in zip(raw.tolist(), out.tolist(), strict=True):
        r = 2.5 / (1 + math.exp(-a))
        phi = math.pi * math.tanh(b)
        assert (x, y) == pytest.approx((r * math.cos(phi), r * math.sin(phi)), abs=1e-5)


def test_frames_are_inverse():
    g = torch.Generator().manual_seed(0)
    pose = torch.cat(
        [torch.rand(5, 2, generator=g) * 10, (torch.rand(5, 1, generator=g) - 0.5) * 6], -1
    )
    xy = torch.randn(5, 2, generator=g)
    assert torch.allclose(to_robot_frame(to_world_frame(xy, pose), pose), xy, atol=1e-5)


def test_subgoal_env_specs_and_bookkeeping():
    env = make_go_dwa_env("sparse", num_envs=3, seed=1, steps=3, dwa=FAST_DWA, max_decisions=4)
    check_env_specs(env)
    td = env.reset()
    for k in range(1, 5):
        td[keys.ACTION] = torch.tensor([[1.0, 0.0]] * 3)
        nxt = env.step(td)[keys.NEXT]
        seg_tau = env.last_segments[..., 5].sum(-1)
        assert torch.allclose(nxt[keys.DURATION].squeeze(-1), seg_tau)
        assert (nxt[keys.DURATION] <= 3 * FAST_DWA.control_period + 1e-6).all()
        assert nxt[keys.DECISIONS].squeeze(-1).tolist() == [k] * 3
        if nxt[keys.DONE].any():
            break
        td = nxt.clone(False)
    else:
        assert nxt[keys.TRUNCATED].all(), "the 4th decision must truncate"


def test_go_dwa_through_make_env_and_nan_action():
    env = make_env("sparse", num_envs=2, action=ActionConfig(kind="subgoal", subgoal_steps=2))
    assert env.action_spec.shape[-1] == 2
    td = env.reset()
    td[keys.ACTION] = torch.full((2, 2), float("nan"))
    with pytest.raises(ValueError, match="NaN"):
        env.step(td)


def test_planning_time_counts_the_inner_dwa():
    """GO-DWA plans twice: the sub-goal policy, then DWA inside the env's step. The evaluation's
    planning time holds both. A DWA slowed by a known sleep bounds it from below: every
    decision makes at least one DWA call, whose time is shared by the 2 robots."""
    from afst_rl.episodes import run_episodes

    env = make_go_dwa_env("sparse", num_envs=2, seed=3, steps=2, dwa=FAST_DWA, max_decisions=3)
    env.set_seed(3)
    inner, calls, pause = env.dwa, [], 0.02

    def slow_dwa(td):
        calls.append(1)
        time.sleep(pause)
        return inner(td)

    env.dwa = slow_dwa

    def policy(td):
        return td.set(keys.ACTION, torch.zeros(2, 2))  # the sub-goal 1.25 m straight ahead

    summary = run_episodes(env, policy, episodes=4)
    assert calls, "the inner DWA never ran"
    for r in summary.records:
        assert r.planning_time >= r.decisions * pause / 2, (r.planning_time, r.decisions)
    # and no more than the calls made: (calls x (sleep + DWA)) / 2 robots in all, with room for
    # DWA's own compute, which the sleep does not bound
    assert sum(r.planning_time for r in summary.records) <= len(calls) * (pause + 0.5) / 2
