"""The "trail" observation (two breadcrumbs of the driven path) and networks that read it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from afst_rl import keys
from afst_rl.envs import NavigationEnv
from afst_rl.modules import NetworkSpec, make_actor, make_value
from afst_rl.modules.networks import NavigationNet
from afst_rl.world import FromMap, GridMap


def open_env(tasks) -> NavigationEnv:
    grid = GridMap(np.zeros((200, 200), np.uint8), 0.05, name="open")
    return NavigationEnv(FromMap(grid, tasks=tasks), num_envs=len(tasks))


def test_breadcrumbs_follow_a_hand_loop():
    """Robot 0 drives straight east 0.3 m per decision, robot 1 turns on the spot; the trail
    in the robot frame equals the crumbs of a hand-written rule (drop one where the robot is
    once it is 0.5 m from the newest)."""
    env = open_env([[1.0, 5.0, 0.0, 9.5, 5.0], [5.0, 2.0, 0.0, 9.0, 9.0]])
    td = env.reset()
    assert torch.equal(td[keys.TRAIL], torch.zeros(2, 4))
    x, crumbs = 1.0, [1.0, 1.0]
    action = torch.tensor([[0.5, 0.0, 0.6], [0.0, 0.9, 0.5]])
    for _ in range(7):
        td["action"] = action
        td = env.step(td)["next"]
        x += 0.3
        if x - crumbs[0] >= 0.5 - 1e-6:
            crumbs = [x, crumbs[0]]
        expected = torch.tensor([crumbs[0] - x, 0.0, crumbs[1] - x, 0.0])
        torch.testing.assert_close(td[keys.TRAIL][0], expected, atol=1e-4, rtol=0)
        # turning on the spot drops no crumb: both stay where it stands
        torch.testing.assert_close(td[keys.TRAIL][1], torch.zeros(4), atol=1e-5, rtol=0)
    # a reset robot starts its trail afresh
    td["_reset"] = torch.tensor([[True], [False]])
    td = env.reset(td)
    assert torch.equal(td[keys.TRAIL][0], torch.zeros(4))


def test_trail_is_in_the_robot_frame():
    """Facing north (yaw pi/2) after driving north: the crumbs lie behind, at -x."""
    env = open_env([[5.0, 1.0, math.pi / 2, 5.0, 9.5]])
    td = env.reset()
    for _ in range(3):
        td["action"] = torch.tensor([[0.5, 0.0, 0.6]])
        td = env.step(td)["next"]
    trail = td[keys.TRAIL][0]
    torch.testing.assert_close(trail, torch.tensor([-0.3, 0.0, -0.9, 0.0]), atol=1e-4, rtol=0)


@pytest.mark.parametrize("trail", [False, True])
def test_networks_read_the_trail_only_when_asked(trail):
    spec = NetworkSpec(channels=(4, 4), hidden=16, goal_hidden=8, trail=trail)
    obs = {
        keys.LOCAL_MAP: torch.rand(5, 1, 48, 48),
        keys.GOAL: torch.randn(5, 2),
        keys.TRAIL: torch.randn(5, 4),
    }
    actor, value = make_actor(2, spec), make_value(spec)
    assert (keys.TRAIL in actor.in_keys) == trail and (keys.TRAIL in value.in_keys) == trail
    net = NavigationNet(3, spec)
    with torch.no_grad():
        a = net(obs[keys.LOCAL_MAP], obs[keys.GOAL], obs[keys.TRAIL])
        b = net(obs[keys.LOCAL_MAP], obs[keys.GOAL], obs[keys.TRAIL] + 1.0)
    assert torch.equal(a, b) != trail  # the output depends on the trail exactly when it is read
    if trail:
        with pytest.raises(ValueError, match="trail"):
            net(obs[keys.LOCAL_MAP], obs[keys.GOAL])


def test_trail_policy_trains_evaluates_and_is_refused_by_export(tmp_path):
    """End to end: a tiny run with network.trail trains, its checkpoint acts in the env, and the
    exporter, which has no trail, refuses it with the reason."""
    from tiny_runs import TINY_NET, tiny_config

    from afst_rl.checkpoint import CheckpointError
    from afst_rl.deploy.policy import load_decision_net
    from afst_rl.episodes import run_episodes
    from afst_rl.evaluation.policies import load_learned
    from afst_rl.training.factory import make_env
    from afst_rl.training.train import train

    net = NetworkSpec(**{**TINY_NET.to_dict(), "channels": TINY_NET.channels, "trail": True})
    train(tiny_config(tmp_path, network=net))
    loaded = load_learned(tmp_path / "last.pt")
    assert keys.TRAIL in loaded.policy.in_keys
    env = make_env("sparse", num_envs=4, seed=10000, action=loaded.action, track_return=False)
    assert run_episodes(env, loaded.policy, 4).episodes == 4
    with pytest.raises(CheckpointError, match="trail"):
        load_decision_net(tmp_path / "last.pt")
