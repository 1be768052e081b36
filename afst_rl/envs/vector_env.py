"""Native gymnasium vector env over the batched core: one torch step for all N robots.

``gymnasium.make_vec("afst_rl/Navigation-v0", num_envs=N, scenario="sparse")`` returns a
:class:`NavigationVectorEnv`; ``vectorization_mode="sync"`` still gives gymnasium's
SyncVectorEnv over N single :class:`~afst_rl.envs.gym_env.NavigationGymEnv`, and both give the
same observations, rewards, terminations, truncations and infos for the same seeds and actions.

Gymnasium conventions kept:

- Autoreset is gymnasium's default ``AutoresetMode.NEXT_STEP``: the step after a robot's episode
  ends resets it, ignores its action and returns its first observation with reward 0, not
  terminated and not truncated, and the reset's info.
- ``reset(seed=s)`` seeds robot i with ``s + i`` (a list gives one seed per robot, ``None``
  entries go on with their stream); ``reset()`` goes on with each robot's stream. Robot i plays
  the episode stream of its seed exactly as a single env reset with that seed would. Before the
  first seeded reset robot i plays the stream of ``seed + i`` (constructor argument).
- ``options={"reset_mask": mask}`` resets only the robots in the bool [N] mask.
- ``info`` holds the single env's entries as arrays [N] (pose [N, 3]) with gymnasium's ``"_name"``
  masks; it has no ``"episode"`` key, so ``gymnasium.wrappers.vector.RecordEpisodeStatistics``
  can add its own.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from tensordict import TensorDict, TensorDictBase

from afst_rl import keys
from afst_rl.envs.gym_env import batch_info, batch_observation, make_spaces
from afst_rl.envs.navigation import NavigationEnv
from afst_rl.world import Episode, Scenario


class _RobotStreams:
    """Scenario stand-in inside the core: a partial reset asks the scenario for one episode per
    resetting robot, and this hands out the queued episode of each robot's own seeded stream
    (the core itself keeps one stream for all robots)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.queue: list[Episode] = []

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("scenario", "queue"):
            raise AttributeError(name)
        return getattr(self.scenario, name)

    def episode(self, seed: int, index: int) -> Episode:
        if not self.queue:
            raise RuntimeError(
                "NavigationVectorEnv: the core asked for more episodes than it resets"
            )
        return self.queue.pop(0)

    def episodes(self, seed: int, count: int, first: int = 0) -> list[Episode]:
        return [self.episode(seed, first + i) for i in range(count)]


class NavigationVectorEnv(gym.vector.VectorEnv):
    """N robots in one batched :class:`NavigationEnv` behind gymnasium's VectorEnv API.

    Observation and action spaces are the single env's, batched: ``local_map`` [N, 1, 48, 48],
    ``goal`` [N, 2], action [N, 3] = (v [m/s], omega [rad/s], d [s]) (clipped to the limits by
    the core).

    Args:
        num_envs: N robots. Defaults to 1.
        seed: robot i plays the stream of ``seed + i`` until ``reset(seed=...)``. Defaults to 0.
        render_mode: only None (render a single env to look at episodes).
        **kwargs: passed to :class:`NavigationEnv` (scenario, mode, max_decisions, ...).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self, num_envs: int = 1, seed: int = 0, render_mode: str | None = None, **kwargs
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"NavigationVectorEnv does not render (render_mode={render_mode!r}); render a "
                "single env: gymnasium.make('afst_rl/Navigation-v0', render_mode='rgb_array')"
            )
        self.core = NavigationEnv(num_envs=num_envs, seed=seed, **kwargs)
        self.streams = _RobotStreams(self.core.scenario)
        self.core.scenario = self.streams
        self.num_envs = num_envs
        self.render_mode = None
        self.single_observation_space, self.single_action_space = make_spaces(self.core)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._seeds = np.arange(num_envs, dtype=np.int64) + int(seed)  # stream of each robot
        self._next_index = np.zeros(num_envs, dtype=np.int64)  # next episode in that stream
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._td: TensorDictBase | None = None

    # ------------------------------------------------------------------ resets
    def _reset_robots(self, mask: np.ndarray) -> TensorDictBase:
        """One partial reset of the core for the robots in ``mask``, each into the next episode
        of its own stream; returns the core's full-batch reset output."""
        idx = np.flatnonzero(mask)
        scenario = self.streams.scenario
        episodes = [scenario.episode(int(self._seeds[i]), int(self._next_index[i])) for i in idx]
        self.streams.queue = list(episodes)
        self._next_index[idx] += 1
        reset = torch.as_tensor(mask, dtype=torch.bool).reshape(self.num_envs, 1)
        # The core's _reset returns the full-batch state, as its contract says; reset() would
        # also merge it into an input tensordict, which this wrapper has none of.
        td = self.core._reset(TensorDict({"_reset": reset}, batch_size=[self.num_envs]))
        loaded = all(self.core.episodes[i] is ep for i, ep in zip(idx, episodes, strict=True))
        if self.streams.queue or not loaded:
            raise RuntimeError(
                "NavigationEnv._reset no longer loads one scenario episode per reset robot, in "
                "robot order; NavigationVectorEnv._reset_robots must follow it"
            )
        return td

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        super().reset(seed=seed if isinstance(seed, int) else None)
        n = self.num_envs
        if isinstance(seed, int):
            seed = [seed + i for i in range(n)]
        if seed is not None:
            if len(seed) != n:
                raise ValueError(f"a list of seeds needs num_envs={n} entries, got {len(seed)}")
            for i, s in enumerate(seed):
                if s is not None:
                    self._seeds[i], self._next_index[i] = int(s), 0
        mask = np.ones(n, dtype=bool)
        if options and "reset_mask" in options:
            mask = options["reset_mask"]
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
                raise ValueError(
                    f"options['reset_mask'] must be a bool numpy array of shape ({n},)"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] resets no robot: set at least one True")
        self._td = self._reset_robots(mask)
        self._autoreset[mask] = False
        info = batch_info(self._td)
        info.update({f"_{k}": mask.copy() for k in list(info)})
        return batch_observation(self._td), info

    # ------------------------------------------------------------------ step
    def step(self, actions):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        action = torch.as_tensor(np.asarray(actions, dtype=np.float32))
        if action.shape != (n, 3):
            raise ValueError(
                f"actions are (v, ω, d) per robot: v [m/s], ω [rad/s], d [s], shape ({n}, 3) for "
                f"{n} robot(s); got shape {tuple(action.shape)}"
            )
        resetting = self._autoreset.copy()  # robots whose episode ended on the last step
        if resetting.any():
            action = action.clone()
            action[torch.from_numpy(resetting)] = 0.0  # they stand still; their action is ignored
        td = self._td.clone(False)
        td[keys.ACTION] = action
        nxt = self.core.step(td)[keys.NEXT]
        reward = nxt[keys.REWARD][:, 0].numpy().astype(np.float64)
        terminated = nxt[keys.TERMINATED][:, 0].numpy().copy()
        truncated = nxt[keys.TRUNCATED][:, 0].numpy().copy()
        info = batch_info(nxt)
        if resetting.any():
            nxt = self._reset_robots(resetting)
            reset_info = batch_info(nxt)
            for k, v in info.items():
                v[resetting] = reset_info[k][resetting]
            reward[resetting] = 0.0
            terminated[resetting] = False
            truncated[resetting] = False
        self._td = nxt
        self._autoreset = terminated | truncated
        info.update({f"_{k}": np.ones(n, dtype=bool) for k in list(info)})
        return batch_observation(nxt), reward, terminated, truncated, info
