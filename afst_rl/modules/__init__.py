"""Policy and value networks."""

from afst_rl.modules.networks import (
    NavigationNet,
    NetworkSpec,
    goal_features,
    make_actor,
    make_value,
)

__all__ = ["NavigationNet", "NetworkSpec", "goal_features", "make_actor", "make_value"]
