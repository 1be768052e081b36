"""SMDP advantage estimators against a hand-written recursion (paper Sec. III-D, EGAE).

EGAE: A_i = delta_i + lambda gamma^tau_i A_{i+1} (1 - done_i),
delta_i = r_i + gamma^tau_i V(s_{i+1}) (1 - terminated_i) - V(s_i), gamma per second.
"""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives.value import GAE

from afst_rl import keys
from afst_rl.objectives import EGAE, ESTIMATORS, SMDPTD0, make_estimator

B, T, OBS = 3, 9, 4


def value_net(seed: int = 0) -> TensorDictModule:
    torch.manual_seed(seed)
    return TensorDictModule(nn.Linear(OBS, 1), in_keys=["obs"], out_keys=[keys.STATE_VALUE])


def batch(seed: int = 0, durations: torch.Tensor | None = None) -> TensorDict:
    """Random [B, T] transitions with episode ends inside the batch, terminated and truncated.

    ``next.obs`` of a step that ends an episode is that episode's last observation; the next
    step's ``obs`` is a fresh reset (different from it), as a collector writes them.
    """
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(B, T + 1, OBS, generator=g)
    nxt = obs[:, 1:].clone()
    terminated = torch.zeros(B, T, 1, dtype=torch.bool)
    truncated = torch.zeros(B, T, 1, dtype=torch.bool)
    terminated[0, 2] = True  # arrival / collision
    truncated[0, 6] = True  # time limit: bootstrap, but cut the recursion
    truncated[1, 3] = True
    terminated[1, 7] = True
    terminated[2, T - 1] = True  # an end at the batch boundary; row 2 has one episode only
    done = terminated | truncated
    nxt[done.squeeze(-1)] = torch.randn(int(done.sum()), OBS, generator=g)  # final obs != reset obs
    reward = torch.randn(B, T, 1, generator=g)
    drawn = 0.05 + 2.0 * torch.rand(B, T, 1, generator=g)  # executed durations tau [s]
    durations = drawn if durations is None else durations
    return TensorDict(
        {
            "obs": obs[:, :-1],
            keys.NEXT: {
                "obs": nxt,
                keys.REWARD: reward,
                keys.DONE: done,
                keys.TERMINATED: terminated,
                keys.TRUNCATED: truncated,
                keys.DURATION: durations,
            },
        },
        batch_size=[B, T],
    )


def by_hand(data: TensorDict, net, gamma: float, lmbda: float, use_duration: bool = True):
    """The SMDP GAE recursion as plain Python loops over each row (backwards in time)."""
    with torch.no_grad():
        v = net(data.select("obs").clone())[keys.STATE_VALUE].squeeze(-1).tolist()
        v_next = net(data[keys.NEXT].select("obs").clone())[keys.STATE_VALUE].squeeze(-1).tolist()
    nxt = data[keys.NEXT]
    r = nxt[keys.REWARD].squeeze(-1).tolist()
    done = nxt[keys.DONE].squeeze(-1).tolist()
    term = nxt[keys.TERMINATED].squeeze(-1).tolist()
    tau = nxt[keys.DURATION].squeeze(-1).tolist()
    adv = [[0.0] * T for _ in range(B)]
    target = [[0.0] * T for _ in range(B)]
    for b in range(B):
        a_next = 0.0
        for i in reversed(range(T)):
            disc = gamma ** tau[b][i] if use_duration else gamma
            delta = r[b][i] + disc * v_next[b][i] * (1.0 - term[b][i]) - v[b][i]
            a = delta + lmbda * disc * a_next * (1.0 - done[b][i])
            adv[b][i], target[b][i] = a, a + v[b][i]
            a_next = a
    return torch.tensor(adv).unsqueeze(-1), torch.tensor(target).unsqueeze(-1)


@pytest.mark.parametrize("lmbda", [0.95, 1.0, 0.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_egae_matches_smdp_recursion(seed, lmbda):
    net, data = value_net(seed), batch(seed)
    gamma = 0.975
    out = EGAE(gamma=gamma, lmbda=lmbda, value_network=net)(data.clone())
    adv, target = by_hand(data, net, gamma, lmbda)
    torch.testing.assert_close(out["advantage"], adv, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(out["value_target"], target, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(out["value_target"], out["advantage"] + out[keys.STATE_VALUE])


def test_egae_depends_on_durations():
    """Same data with other durations gives other advantages (the gamma^tau is really used)."""
    net = value_net()
    data = batch(0)
    slow = batch(0, durations=data[keys.NEXT, keys.DURATION] * 2)
    a = EGAE(gamma=0.9, lmbda=0.95, value_network=net)(data.clone())["advantage"]
    b = EGAE(gamma=0.9, lmbda=0.95, value_network=net)(slow.clone())["advantage"]
    assert not torch.allclose(a, b, atol=1e-3)
    torch.testing.assert_close(b, by_hand(slow, net, 0.9, 0.95)[0], rtol=1e-5, atol=1e-5)


def test_egae_truncation_bootstraps_but_cuts_recursion():
    """Truncated step: its advantage is r + gamma^tau V(final obs) - V; the step before it does
    not see the episode after the reset."""
    net, data = value_net(), batch(0)
    gamma, lmbda = 0.975, 0.95
    adv = EGAE(gamma=gamma, lmbda=lmbda, value_network=net)(data.clone())["advantage"]
    with torch.no_grad():
        v = net(data[0, 6].select("obs").clone())[keys.STATE_VALUE]
        v_final = net(data[keys.NEXT][0, 6].select("obs").clone())[keys.STATE_VALUE]
    nxt = data[keys.NEXT][0, 6]
    expected = nxt[keys.REWARD] + gamma ** nxt[keys.DURATION] * v_final - v
    torch.testing.assert_close(adv[0, 6], expected, rtol=1e-5, atol=1e-6)
    # terminated step: no bootstrap at all
    with torch.no_grad():
        v2 = net(data[0, 2].select("obs").clone())[keys.STATE_VALUE]
    torch.testing.assert_close(adv[0, 2], data[keys.NEXT][0, 2][keys.REWARD] - v2)
    # changing rewards after an episode end does not change advantages before it
    other = data.clone()
    other[keys.NEXT, keys.REWARD][0, 7:] += 100.0
    adv2 = EGAE(gamma=gamma, lmbda=lmbda, value_network=net)(other)["advantage"]
    torch.testing.assert_close(adv2[0, :7], adv[0, :7])
    assert not torch.allclose(adv2[0, 7:], adv[0, 7:])


def test_egae_with_unit_durations_is_plain_gae():
    net = value_net(3)
    data = batch(3, durations=torch.ones(B, T, 1))
    gamma, lmbda = 0.99, 0.9
    smdp = EGAE(gamma=gamma, lmbda=lmbda, value_network=net)(data.clone())
    plain = GAE(gamma=gamma, lmbda=lmbda, value_network=net)(data.clone())
    torch.testing.assert_close(smdp["advantage"], plain["advantage"], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(smdp["value_target"], plain["value_target"], rtol=1e-5, atol=1e-6)


def test_td0_is_one_step_smdp_td():
    net, data = value_net(4), batch(4)
    gamma = 0.975
    est = make_estimator("td0", net, gamma)
    assert isinstance(est, SMDPTD0)
    out = est(data.clone())
    with torch.no_grad():
        v = net(data.select("obs").clone())[keys.STATE_VALUE]
        v_next = net(data[keys.NEXT].select("obs").clone())[keys.STATE_VALUE]
    nxt = data[keys.NEXT]
    not_term = (~nxt[keys.TERMINATED]).float()
    expected = nxt[keys.REWARD] + gamma ** nxt[keys.DURATION] * v_next * not_term - v
    torch.testing.assert_close(out["advantage"], expected, rtol=1e-5, atol=1e-6)
    # TD(0) is EGAE with lambda = 0
    torch.testing.assert_close(
        out["advantage"], by_hand(data, net, gamma, 0.0)[0], rtol=1e-5, atol=1e-5
    )


def test_make_estimator_egae_and_gae():
    net, data = value_net(5), batch(5)
    egae = make_estimator("egae", net, 0.975, 0.9)
    assert isinstance(egae, EGAE)
    torch.testing.assert_close(
        egae(data.clone())["advantage"], by_hand(data, net, 0.975, 0.9)[0], rtol=1e-5, atol=1e-5
    )
    # "gae" ignores durations: gamma per decision
    gae = make_estimator("gae", net, 0.99, 0.9)
    assert not isinstance(gae, EGAE)
    a = gae(data.clone())["advantage"]
    torch.testing.assert_close(
        a, by_hand(data, net, 0.99, 0.9, use_duration=False)[0], rtol=1e-5, atol=1e-5
    )
    other = batch(5, durations=data[keys.NEXT, keys.DURATION] * 3)
    torch.testing.assert_close(gae(other)["advantage"], a)


def test_make_estimator_unknown_kind():
    assert set(ESTIMATORS) == {"egae", "td0", "gae"}
    with pytest.raises(ValueError, match="unknown advantage estimator"):
        make_estimator("vtrace", value_net(), 0.99)


@pytest.mark.parametrize("bootstrap", [True, False])
def test_trainer_advantage_timeout_bootstrap(bootstrap):
    """The trainer's advantage step (value network outside the estimator) equals the hand-written
    recursion; with bootstrap_timeouts=False a timeout ends the return like a termination."""
    from afst_rl.training.ppo import estimate_advantage

    net = value_net(3)
    data = batch(4)
    expected_data = data.clone()
    if not bootstrap:
        expected_data[keys.NEXT, keys.TERMINATED] = expected_data[keys.NEXT, keys.DONE].clone()
    adv_ref, target_ref = by_hand(expected_data, net, 0.975, 0.95)
    estimate_advantage(data, net, make_estimator("egae", None, 0.975, 0.95), bootstrap)
    torch.testing.assert_close(data["advantage"], adv_ref, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(data["value_target"], target_ref, rtol=1e-5, atol=1e-5)
    # the two settings differ exactly where a timeout is (row 0 step 6, row 1 step 3) and before it
    other = batch(4)
    estimate_advantage(other, net, make_estimator("egae", None, 0.975, 0.95), not bootstrap)
    differs = (other["advantage"] - data["advantage"]).abs().squeeze(-1) > 1e-6
    assert differs[0, 6] and differs[1, 3] and not differs[0, 7:].any() and not differs[2].any()


class CountingValue(TensorDictModule):
    """``value_net`` that records how many rows each call evaluates."""

    def __init__(self, seed: int = 0) -> None:
        torch.manual_seed(seed)
        super().__init__(nn.Linear(OBS, 1), in_keys=["obs"], out_keys=[keys.STATE_VALUE])
        self.rows: list[int] = []

    def forward(self, td, *args, **kwargs):
        self.rows.append(td.numel())
        return super().forward(td, *args, **kwargs)


def test_next_state_value_reuses_state_value_inside_trajectories():
    """V(s') equals a full pass over the next observations, and the network only sees the last
    column and the steps that end an episode (their s' is not the next step's s)."""
    from afst_rl.training.ppo import next_state_value

    data, net = batch(5), CountingValue(2)
    with torch.no_grad():
        net(data)
        full = net(data[keys.NEXT].select("obs").clone())[keys.STATE_VALUE]
        net.rows.clear()
        next_state_value(data, net)
    torch.testing.assert_close(data[keys.NEXT, keys.STATE_VALUE], full, rtol=0, atol=1e-6)
    done = data[keys.NEXT, keys.DONE].squeeze(-1)
    assert net.rows == [B + int(done[:, :-1].sum())] == [B + 4]


def test_collector_batches_chain_next_observation_to_observation(tmp_path):
    """The invariant the reuse relies on, on a real collector batch: next obs at t is obs at t+1
    unless the step ended an episode; and V(s') by reuse equals V of every next observation."""
    from tiny_runs import tiny_config

    from afst_rl.modules.networks import observation_keys
    from afst_rl.training.collect import make_collector
    from afst_rl.training.ppo import build_networks, next_state_value

    cfg = tiny_config(tmp_path, frames_per_batch=8 * 40, total_frames=8 * 40)
    actor, value = build_networks(cfg)
    collector = make_collector(cfg, actor, cfg.total_frames)
    data = next(iter(collector)).reshape(cfg.num_envs, -1)
    collector.shutdown()
    done = data[keys.NEXT, keys.DONE].squeeze(-1)[:, :-1]
    assert done.any() and not done.all()
    for key in observation_keys(cfg.network):
        nxt, obs = data[keys.NEXT, key][:, :-1], data[key][:, 1:]
        assert torch.equal(nxt[~done], obs[~done]), key
    with torch.no_grad():
        value(data)
        full = value(data[keys.NEXT].clone())[keys.STATE_VALUE]
        next_state_value(data, value)
    torch.testing.assert_close(data[keys.NEXT, keys.STATE_VALUE], full, rtol=1e-5, atol=1e-6)
