"""afst_rl: Adaptive Forward Simulation Time (AFST) robot navigation on TorchRL.

Reference: Chen et al., "Reinforcement Learning for Robot Navigation with Adaptive Forward
Simulation Time (AFST) in a Semi-Markov Model".
"""

from afst_rl import wait_policy

# Spin when the cores are free, wait passively beside another job; libgomp reads the policy when
# torch loads it, so this runs ahead of any torch import (afst_rl/wait_policy.py).
wait_policy.choose()

__version__ = "0.1.0"
