"""Potential-based form of the approach reward, for the SMDP (escape evidence of issue 7).

The environment pays r_app = epsilon_a (d - d') for progress from distance d to d' [m]. With
discount gamma per second and a decision that lasts tau [s], the potential-based shaping of
Ng et al. (1999) with Phi(s) = -epsilon_a d is F = gamma^tau Phi(s') - Phi(s)
= epsilon_a (d - gamma^tau d'), which leaves the optimal policy of the other reward terms
unchanged. It differs from r_app by epsilon_a (1 - gamma^tau) d'.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from afst_rl import keys


def add_potential_shaping(data: TensorDictBase, gamma: float, approach: float) -> None:
    """Turn the approach term of ``("next", "reward")`` [*, 1] into its potential-based form in
    place: add ``approach * (1 - gamma ** tau) * d'``, with tau = ``("next", "duration")`` [s]
    and d' = |``("next", "goal")``| [m] (the final observation at an episode's end)."""
    nxt = data[keys.NEXT]
    tau = nxt[keys.DURATION]
    after = torch.linalg.vector_norm(nxt[keys.GOAL], dim=-1, keepdim=True)
    nxt[keys.REWARD] = nxt[keys.REWARD] + approach * (1.0 - gamma**tau) * after
