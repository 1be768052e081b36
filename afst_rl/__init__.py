"""afst_rl: Adaptive Forward Simulation Time (AFST) robot navigation on TorchRL.

Reference: Chen et al., "Reinforcement Learning for Robot Navigation with Adaptive Forward
Simulation Time (AFST) in a Semi-Markov Model".
"""

import os

# OpenMP threads that spin while they wait steal the cores from a second job (an eval beside a
# training run) and slow both several-fold; passive waiting keeps each within about 2x. It must
# be set before torch loads its OpenMP runtime, so it lives here, ahead of any torch import.
# Collector worker processes inherit it. Set OMP_WAIT_POLICY yourself to override.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
