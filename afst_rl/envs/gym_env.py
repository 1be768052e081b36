"""Gymnasium view of the same simulator core (one robot), for users of other RL libraries.

``gymnasium.make("afst_rl/Navigation-v0", scenario="sparse")``: observation is a Dict of
``local_map`` [1, 48, 48] and ``goal`` [2]; action is Box (v [m/s], omega [rad/s], d [s]);
``info`` carries the executed ``duration`` tau and the episode bookkeeping.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from afst_rl import keys
from afst_rl.envs.navigation import NavigationEnv

INFO_KEYS = (
    keys.DURATION,
    keys.COLLISION,
    keys.ARRIVAL,
    keys.PATH_LENGTH,
    keys.SIM_TIME,
    keys.DECISIONS,
    keys.POSE,
    keys.EPISODE,
)


class NavigationGymEnv(gym.Env):
    """Single-robot gymnasium environment. Keyword arguments go to :class:`NavigationEnv`."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, render_mode: str | None = None, **kwargs) -> None:
        kwargs.pop("num_envs", None)
        self.core = NavigationEnv(num_envs=1, **kwargs)
        size = self.core.rasterizer.size
        self.observation_space = gym.spaces.Dict(
            {
                keys.LOCAL_MAP: gym.spaces.Box(0.0, 1.0, (1, size, size), np.float32),
                keys.GOAL: gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
            }
        )
        spec = self.core.action_spec
        self.action_space = gym.spaces.Box(
            spec.space.low[0].numpy(), spec.space.high[0].numpy(), (3,), np.float32
        )
        self.render_mode = render_mode
        self._td = None
        self._path: list[np.ndarray] = []

    def _obs(self, td) -> dict:
        return {k: td[k][0].numpy().astype(np.float32) for k in (keys.LOCAL_MAP, keys.GOAL)}

    def _info(self, td) -> dict:
        return {k: td[k][0].numpy().copy() for k in INFO_KEYS}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.set_seed(seed)
        self._td = self.core.reset()
        self._path = [self._td[keys.POSE][0].numpy().copy()]
        return self._obs(self._td), self._info(self._td)

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        td = self._td.clone(False)
        td[keys.ACTION] = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, 3)
        nxt = self.core.step(td)[keys.NEXT]
        self._td = nxt
        self._path.append(nxt[keys.POSE][0].numpy().copy())
        return (
            self._obs(nxt),
            float(nxt[keys.REWARD][0, 0]),
            bool(nxt[keys.TERMINATED][0, 0]),
            bool(nxt[keys.TRUNCATED][0, 0]),
            self._info(nxt),
        )

    def render(self):
        if self.render_mode != "rgb_array" or self._td is None:
            return None
        from afst_rl.evaluation.render import render_trajectory

        ep = self.core.current_episode(0)
        poses = np.array(self._path)
        img = render_trajectory(
            ep.grid_map, poses[:, :2], poses[:, :2], ep.start, ep.goal, self.core.robot.radius
        )
        return img[..., ::-1].copy()
