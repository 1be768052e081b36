"""Builders that turn plain settings into envs, transforms and estimators (picklable for workers)."""

from __future__ import annotations

import dataclasses

from torchrl.envs import Compose, RewardSum, TransformedEnv

from afst_rl.actions import ACTION_KINDS, ActionConfig  # noqa: F401 - ACTION_KINDS for users
from afst_rl.envs import NavigationEnv, RewardSpec

COLLECTORS = ("sync", "multisync", "ray")  # built by afst_rl.training.collect.make_collector


def make_env(
    scenario: str = "sparse",
    num_envs: int = 1,
    seed: int = 0,
    mode: str = "mode1",
    action: ActionConfig | None = None,
    track_return: bool = True,
    **env_kwargs,
) -> TransformedEnv:
    """A NavigationEnv behind the policy-action transform (and an episode-return counter)."""
    action = action or ActionConfig()
    if action.kind == "subgoal":
        from afst_rl.baselines.go_dwa import make_go_dwa_env

        env = make_go_dwa_env(
            scenario,
            num_envs=num_envs,
            seed=seed,
            mode=mode,
            steps=action.subgoal_steps,
            **env_kwargs,
        )
        env.max_radius = action.subgoal_radius
        return TransformedEnv(env, RewardSum()) if track_return else TransformedEnv(env)
    env_kwargs.setdefault("max_duration", action.duration_cap)
    if action.kind == "tp":  # the per-decision penalty is -decision x tau_TP (paper Eq. 5)
        reward = env_kwargs.get("reward") or RewardSpec()
        env_kwargs["reward"] = dataclasses.replace(reward, tau_tp=action.tau_tp)
    base = NavigationEnv(scenario, num_envs=num_envs, seed=seed, mode=mode, **env_kwargs)
    transforms = [action.transform(base.robot)]
    if track_return:
        transforms.append(RewardSum())
    return TransformedEnv(base, Compose(*transforms))


def scenario_kwargs(cfg) -> dict:
    """The scenario arguments of a run's envs (``cfg``: a TrainConfig): the map and tasks
    files of ``scenario=from_map`` (each env loads them itself, so worker processes get paths,
    not arrays); none for the other scenarios."""
    if cfg.scenario != "from_map":
        return {}
    return {"map": cfg.map, "resolution": cfg.map_resolution, "tasks": cfg.tasks}
