"""afst_rl: Adaptive Forward Simulation Time (AFST) robot navigation on TorchRL.

Reference: Chen et al., "Reinforcement Learning for Robot Navigation with Adaptive Forward
Simulation Time (AFST) in a Semi-Markov Model".
"""

__version__ = "0.1.0"
