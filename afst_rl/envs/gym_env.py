"""Gymnasium view of the same simulator core (one robot), for users of other RL libraries.

``gymnasium.make("afst_rl/Navigation-v0", scenario="sparse")``: observation is a Dict of
``local_map`` [1, 48, 48] and ``goal`` [2]; action is Box (v [m/s], omega [rad/s], d [s]).

``info`` follows gymnasium's and Stable-Baselines3's conventions: plain scalars, and no key those
libraries own. ``"episode"`` belongs to RecordEpisodeStatistics / SB3's Monitor (the episode
statistics {"r", "l", "t"}), so our episode index is ``"episode_index"``; ``"is_success"`` is the
arrival flag SB3 reads at the end of an episode for its success rate. The entries:

============== ===== =====================================================================
name           type  meaning
============== ===== =====================================================================
duration       float executed time tau of the last decision [s] (0 after a reset)
collision      bool  the last decision ended in contact
arrival        bool  the last decision ended within the goal radius
is_success     bool  = arrival
path_length    float distance driven in this episode [m]
sim_time       float simulated time elapsed in this episode [s]
decisions      int   decisions taken in this episode
pose           array float32 [3], (x, y, theta) in the world frame [m, m, rad]
episode_index  int   index of the episode within the scenario's seeded stream
============== ===== =====================================================================

The batched view of the same core is :class:`afst_rl.envs.vector_env.NavigationVectorEnv`
(``gymnasium.make_vec``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDictBase

from afst_rl import keys
from afst_rl.envs.navigation import NavigationEnv

# (info name, TensorDict key of the core's output)
INFO_FIELDS = (
    (keys.DURATION, keys.DURATION),
    (keys.COLLISION, keys.COLLISION),
    (keys.ARRIVAL, keys.ARRIVAL),
    (keys.INFO_IS_SUCCESS, keys.ARRIVAL),
    (keys.PATH_LENGTH, keys.PATH_LENGTH),
    (keys.SIM_TIME, keys.SIM_TIME),
    (keys.DECISIONS, keys.DECISIONS),
    (keys.POSE, keys.POSE),
    (keys.INFO_EPISODE_INDEX, keys.EPISODE),
)
OBS_KEYS = (keys.LOCAL_MAP, keys.GOAL)


def make_spaces(core: NavigationEnv) -> tuple[gym.spaces.Dict, gym.spaces.Box]:
    """Single-robot (observation space, action space) of a core env."""
    size = core.rasterizer.size
    observation_space = gym.spaces.Dict(
        {
            keys.LOCAL_MAP: gym.spaces.Box(0.0, 1.0, (1, size, size), np.float32),
            keys.GOAL: gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
        }
    )
    action_space = gym.spaces.Box(
        core.action_low.numpy(), core.action_high.numpy(), (3,), np.float32
    )
    return observation_space, action_space


def batch_observation(td: TensorDictBase) -> dict[str, np.ndarray]:
    """Observations of all robots as float32 arrays [N, ...] (copies: the core keeps its own)."""
    return {k: td[k].numpy().astype(np.float32) for k in OBS_KEYS}


def batch_info(td: TensorDictBase) -> dict[str, np.ndarray]:
    """Info of all robots: one array per name, [N] (pose [N, 3]), in the dtypes gymnasium's
    SyncVectorEnv gives for the single env's values (float64, bool, int64; pose float32)."""
    info = {}
    for name, key in INFO_FIELDS:
        value = td[key].numpy()
        if key == keys.POSE:
            info[name] = value.copy()
        else:
            value = value[:, 0]
            info[name] = value.astype(np.float64) if value.dtype.kind == "f" else value.copy()
    return info


class NavigationGymEnv(gym.Env):
    """Single-robot gymnasium environment. Keyword arguments go to :class:`NavigationEnv`.

    ``reset(seed=s)`` restarts the episode stream of seed ``s`` (episode 0, 1, ... on later
    resets); ``reset()`` goes on with the next episode of the current stream.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, render_mode: str | None = None, **kwargs) -> None:
        if kwargs.pop("num_envs", 1) != 1:
            raise ValueError(
                "NavigationGymEnv is one robot; for N robots in one env use "
                "gymnasium.make_vec('afst_rl/Navigation-v0', num_envs=N)"
            )
        self.core = NavigationEnv(num_envs=1, **kwargs)
        self.observation_space, self.action_space = make_spaces(self.core)
        self.render_mode = render_mode
        self._td = None
        self._path: list[np.ndarray] = []

    def _obs(self, td) -> dict:
        return {k: v[0] for k, v in batch_observation(td).items()}

    def _info(self, td) -> dict:
        return {k: v[0] if v.ndim > 1 else v[0].item() for k, v in batch_info(td).items()}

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
        td[keys.ACTION] = torch.as_tensor(np.asarray(action, dtype=np.float32))[None]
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
