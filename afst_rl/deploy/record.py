"""Decisions recorded from the simulator: what the policy saw (laser scan, local map, goal) and did.

Used to check an exported graph against torch (``afst-export``) and the laser-scan front end
against the simulator (tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from afst_rl import keys
from afst_rl.envs import NavigationEnv
from afst_rl.sim import cast_rays


@dataclass(frozen=True)
class Recording:
    """T recorded decisions.

    Args:
        local_map: float32 [T, 1, 48, 48], the observation's local map.
        goal: float32 [T, 2], goal in the robot frame [m].
        ranges: float32 [T, B], the simulated laser ranges the local map was built from [m]
            (beam i at ``beam_angles(B)[i]`` from the heading; ``laser_range`` = no return).
        action: float32 [T, 3], the policy's (v [m/s], omega [rad/s], d [s]).
        laser_range: the laser's range [m].
    """

    local_map: np.ndarray
    goal: np.ndarray
    ranges: np.ndarray
    action: np.ndarray
    laser_range: float


@torch.no_grad()
def record_decisions(
    net: nn.Module,
    count: int,
    scenario: str = "sparse",
    seed: int = 0,
    num_envs: int = 8,
    **env_kwargs,
) -> Recording:
    """Run ``net`` ((local_map, goal) -> (v, omega, d)) on ``num_envs`` robots, resetting ended
    episodes, until ``count`` decisions are recorded.

    Args:
        net: e.g. a :class:`~afst_rl.deploy.DecisionNet`. count: decisions to record.
        scenario, seed, num_envs, env_kwargs: the :class:`NavigationEnv` to run in.
    """
    env = NavigationEnv(scenario, num_envs=num_envs, seed=seed, **env_kwargs)
    td = env.reset()
    maps, goals, scans, actions = [], [], [], []
    for _ in range(-(-count // num_envs)):
        action = net(td[keys.LOCAL_MAP], td[keys.GOAL])
        maps.append(td[keys.LOCAL_MAP].numpy().copy())
        goals.append(td[keys.GOAL].numpy().copy())
        # the scan behind this observation: the env's own laser on its current state
        scans.append(cast_rays(env.field, env.pose, env.angles, env.laser_range).numpy())
        actions.append(action.numpy().copy())
        td[keys.ACTION] = action
        _, td = env.step_and_maybe_reset(td)
    return Recording(
        np.concatenate(maps)[:count],
        np.concatenate(goals)[:count],
        np.concatenate(scans)[:count],
        np.concatenate(actions)[:count],
        env.laser_range,
    )
