"""Environments: the batched TorchRL NavigationEnv and its gymnasium registration (single env and
native vector env)."""

import gymnasium

from afst_rl.envs.navigation import MODES, NavigationEnv, RewardSpec

GYM_ID = "afst_rl/Navigation-v0"
if GYM_ID not in gymnasium.registry:
    gymnasium.register(
        id=GYM_ID,
        entry_point="afst_rl.envs.gym_env:NavigationGymEnv",
        vector_entry_point="afst_rl.envs.vector_env:NavigationVectorEnv",  # gymnasium.make_vec
    )

__all__ = ["NavigationEnv", "RewardSpec", "MODES", "GYM_ID"]
