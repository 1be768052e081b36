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


class FakeTime:
    """A stand-in for the ``time`` module whose perf_counter moves only when the test says."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now

    def __getattr__(self, name):
        return getattr(time, name)


POLICY_S = 1 / 8  # [s] the sub-goal policy's call on the batch (fake clock)
DWA_S = 1 / 32  # [s] one batched call of the inner DWA (fake clock)


def test_planning_time_counts_the_inner_dwa(monkeypatch):
    """GO-DWA plans twice: the sub-goal policy, then DWA inside the env's step. The evaluation's
    planning time holds both. On a fake clock where the policy's batched call costs POLICY_S
    and each batched DWA call DWA_S, an episode's planning time is exactly its share (1 of the
    2 robots) of the calls made during its decisions, counted here step by step."""
    from afst_rl import episodes
    from afst_rl.baselines import go_dwa
    from afst_rl.episodes import run_episodes

    clock = FakeTime()
    monkeypatch.setattr(episodes, "time", clock)
    monkeypatch.setattr(go_dwa, "time", clock)
    env = make_go_dwa_env("sparse", num_envs=2, seed=3, steps=2, dwa=FAST_DWA, max_decisions=3)
    env.set_seed(3)
    inner, calls = env.dwa, {"dwa": 0}

    def timed_dwa(td):
        calls["dwa"] += 1
        clock.now += DWA_S
        return inner(td)

    env.dwa = timed_dwa

    def policy(td):
        clock.now += POLICY_S
        return td.set(keys.ACTION, torch.zeros(2, 2))  # the sub-goal 1.25 m straight ahead

    steps = []  # per env step: the episode of each robot, and the DWA calls the step made
    real_step = env.step

    def step(td):
        episode = td[keys.EPISODE].reshape(2).tolist()
        before = calls["dwa"]
        out = real_step(td)
        steps.append((episode, calls["dwa"] - before))
        return out

    env.step = step
    summary = run_episodes(env, policy, episodes=4)
    assert [r.index for r in summary.records] == [0, 1, 2, 3]
    assert all(made >= 1 for _, made in steps)  # every decision calls the DWA at least once
    assert any(made == 2 for _, made in steps)  # and some twice (steps=2 inner steps)
    for r in summary.records:
        mine = [made for episode, made in steps for e in episode if e == r.index]
        assert len(mine) == r.decisions  # one env step per decision of the episode
        expected = sum((POLICY_S + made * DWA_S) / 2 for made in mine)
        assert r.planning_time == pytest.approx(expected, rel=1e-12), r
