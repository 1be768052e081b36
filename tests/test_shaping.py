"""Potential-based approach reward: the per-decision form and the telescoping sum."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from afst_rl import keys
from afst_rl.objectives.shaping import add_potential_shaping

EPS, GAMMA = 200.0, 0.975


def trajectory(seed: int = 0, steps: int = 7):
    """One robot's goal vectors [steps + 1, 2] and durations [steps] [s], with the env's
    difference reward eps (d - d') as the whole reward."""
    g = torch.Generator().manual_seed(seed)
    goals = torch.randn(steps + 1, 2, generator=g) * 3.0
    tau = 0.1 + 2.0 * torch.rand(steps, generator=g)
    dist = goals.norm(dim=-1)
    data = TensorDict(
        {
            keys.GOAL: goals[:-1],
            keys.NEXT: {
                keys.GOAL: goals[1:],
                keys.DURATION: tau[:, None],
                keys.REWARD: (EPS * (dist[:-1] - dist[1:]))[:, None],
            },
        },
        batch_size=[steps],
    )
    return data, dist, tau


def test_per_decision_form():
    data, dist, tau = trajectory()
    add_potential_shaping(data, GAMMA, EPS)
    expected = EPS * (dist[:-1] - GAMMA**tau * dist[1:])
    torch.testing.assert_close(data[keys.NEXT, keys.REWARD].squeeze(-1), expected)


def test_discounted_sum_telescopes():
    """sum_i gamma^(t_i) F_i = gamma^(t_n) Phi(s_n) - Phi(s_0), Phi = -eps d, t_i the start time
    of decision i: the shaping adds no return that depends on the route, only on its ends."""
    data, dist, tau = trajectory(1)
    add_potential_shaping(data, GAMMA, EPS)
    start = torch.cat([torch.zeros(1), torch.cumsum(tau, 0)])  # [steps + 1] [s]
    shaped = data[keys.NEXT, keys.REWARD].squeeze(-1).double()
    total = (GAMMA ** start[:-1].double() * shaped).sum()
    closed = GAMMA ** start[-1].double() * (-EPS * dist[-1].double()) + EPS * dist[0].double()
    torch.testing.assert_close(total, closed, rtol=1e-5, atol=1e-3)
    # the plain difference reward does not telescope under discounting
    plain, _, _ = trajectory(1)
    plain_total = (GAMMA ** start[:-1] * plain[keys.NEXT, keys.REWARD].squeeze(-1)).sum()
    assert abs(float(plain_total) - float(closed)) > 1.0
