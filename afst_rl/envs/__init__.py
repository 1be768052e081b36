"""Environments: the batched TorchRL NavigationEnv and its gymnasium registration."""

import gymnasium

from afst_rl.envs.navigation import MODES, NavigationEnv, RewardSpec

GYM_ID = "afst_rl/Navigation-v0"
if GYM_ID not in gymnasium.registry:
    gymnasium.register(id=GYM_ID, entry_point="afst_rl.envs.gym_env:NavigationGymEnv")

__all__ = ["NavigationEnv", "RewardSpec", "MODES", "GYM_ID"]
