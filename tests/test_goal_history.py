"""The authors' stacked state vector (issue 23): ``goal_history`` holds the goal's (x, y, yaw)
in the robot frame at this and the two previous decisions, newest first, zero before an
episode's start, per robot; ``network.goal_frames=3`` policies read it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from afst_rl import keys
from afst_rl.envs import NavigationEnv
from afst_rl.world import FromMap, GridMap

GOALS = [(4.0, 4.0), (1.0, 4.5)]


def _env() -> NavigationEnv:
    """An empty 5 x 5 m room; robot 0 starts at (1, 1) heading +x, robot 1 at (4, 1) heading +y."""
    occ = np.zeros((100, 100), np.uint8)
    occ[[0, -1], :] = occ[:, [0, -1]] = 1
    tasks = [[1.0, 1.0, 0.0, *GOALS[0]], [4.0, 1.0, math.pi / 2, *GOALS[1]]]
    return NavigationEnv(FromMap(GridMap(occ, 0.05), tasks=tasks), num_envs=2)


def _by_hand(pose, goal) -> list[float]:
    """(x, y, yaw) of ``goal`` [m] seen from ``pose`` (x, y, theta), by hand."""
    dx, dy = goal[0] - pose[0], goal[1] - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    x, y = c * dx + s * dy, -s * dx + c * dy
    return [x, y, math.atan2(y, x)]


def test_goal_history_against_a_hand_computation_with_zero_padding_and_per_robot_resets():
    env = _env()
    td = env.reset()
    poses = [td[keys.POSE].tolist()]
    expect0 = [_by_hand(p, g) for p, g in zip(poses[0], GOALS, strict=True)]
    torch.testing.assert_close(td[keys.GOAL_HISTORY][:, 0], torch.tensor(expect0))
    assert torch.equal(td[keys.GOAL_HISTORY][:, 1:], torch.zeros(2, 2, 3))  # zero padding

    move = torch.tensor([[0.5, 0.2, 1.0], [0.4, -0.3, 1.0]])
    for step in range(1, 4):
        td[keys.ACTION] = move
        td = env.step(td)[keys.NEXT]
        poses.append(td[keys.POSE].tolist())
        history = td[keys.GOAL_HISTORY]
        for robot in range(2):
            for frame in range(3):
                k = step - frame  # the decision this frame was observed at
                want = _by_hand(poses[k][robot], GOALS[robot]) if k >= 0 else [0.0, 0.0, 0.0]
                torch.testing.assert_close(
                    history[robot, frame], torch.tensor(want), atol=1e-5, rtol=0
                )

    # robot 0 alone starts its next episode: its history restarts, robot 1's goes on
    before = td[keys.GOAL_HISTORY].clone()
    td["_reset"] = torch.tensor([[True], [False]])
    td = env.reset(td)
    history = td[keys.GOAL_HISTORY]
    torch.testing.assert_close(
        history[0, 0], torch.tensor(_by_hand(td[keys.POSE][0].tolist(), GOALS[0]))
    )
    assert torch.equal(history[0, 1:], torch.zeros(2, 3))
    assert torch.equal(history[1], before[1])


def test_goal_frames_network_reads_the_history_and_is_checked_in_configs(tmp_path):
    from tiny_runs import tiny_config

    from afst_rl.evaluation.policies import load_learned
    from afst_rl.modules import NetworkSpec
    from afst_rl.modules.networks import NavigationNet, observation_keys
    from afst_rl.training.ppo import train_ppo

    spec = NetworkSpec(channels=(4, 4), hidden=16, goal_hidden=8, goal_frames=3)
    assert observation_keys(spec) == [keys.LOCAL_MAP, keys.GOAL, keys.GOAL_HISTORY]
    net = NavigationNet(2, spec)
    maps, goal = torch.rand(2, 1, 48, 48), torch.randn(2, 2)
    history = torch.randn(2, 3, 3)
    out = net(maps, goal, history)
    changed = history.clone()
    changed[:, 2] += 1.0  # the oldest frame matters to a goal_frames=3 network
    assert not torch.equal(net(maps, goal, changed), out)
    two = NavigationNet(2, NetworkSpec(channels=(4, 4), hidden=16, goal_hidden=8, goal_frames=2))
    assert torch.equal(two(maps, goal, changed), two(maps, goal, history))  # it reads 2 frames
    with pytest.raises(ValueError, match="also reads the observations"):
        net(maps, goal)
    train_ppo(tiny_config(tmp_path / "run", network=spec, total_frames=64))
    loaded = load_learned(tmp_path / "run" / "last.pt")
    env = _env()
    assert loaded.policy(env.reset())[keys.ACTION].shape == (2, 2)
    with pytest.raises(ValueError, match="network.goal_frames must be an integer from 1 to 3"):
        tiny_config(tmp_path, network=NetworkSpec(goal_frames=4))
