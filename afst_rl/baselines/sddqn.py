"""SDDQN baseline (paper Sec. V-B-2; Schmoll & Schubert 2021): semi-Markov double DQN over the
discrete actions v in {0, 0.3, 0.6} m/s, omega in {-0.9, 0, 0.9} rad/s, d in {0.4, ..., 2.0} s.

Target: ``r + gamma^tau Q_target(s', argmax_a Q(s', a))`` — torchrl's ``DQNLoss`` with
``double_dqn=True`` (online network selects, target network evaluates) and a TD(0) value
estimator whose discount is raised to the executed duration tau.
"""

from __future__ import annotations

import itertools

import torch
from torchrl.data import OneHot
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, ValueEstimators

from afst_rl import keys
from afst_rl.modules.networks import NavigationNet, NetworkSpec, observation_keys
from afst_rl.objectives.egae import DURATION_KEY
from afst_rl.transforms.action import PolicyAction

LIN_VELS = (0.0, 0.3, 0.6)  # [m/s]
ANG_VELS = (-0.9, 0.0, 0.9)  # [rad/s]
DURATIONS = (0.4, 0.8, 1.2, 1.6, 2.0)  # [s]


def action_table(lin=LIN_VELS, ang=ANG_VELS, durations=DURATIONS) -> torch.Tensor:
    """[A, 3] table of (v, omega, d); A = 3 * 3 * 5 = 45 by default."""
    return torch.tensor(list(itertools.product(lin, ang, durations)), dtype=torch.float32)


class DiscreteTripleAction(PolicyAction):
    """One-hot policy action [N, A] -> base (v, omega, d) [N, 3] from :func:`action_table`."""

    raw = "one-hot choice among the (v, ω, d) triples"

    def __init__(self, table: torch.Tensor | None = None, action_key: str = keys.ACTION) -> None:
        super().__init__(action_key)
        self.register_buffer("table", action_table() if table is None else table)

    @property
    def dim(self) -> int:
        return self.table.shape[0]

    def to_base(self, action: torch.Tensor) -> torch.Tensor:
        if action.shape[-1] != self.dim:
            raise ValueError(
                f"expected a one-hot action over {self.dim} choices, got shape {tuple(action.shape)}"
            )
        return self.table[action.argmax(-1)]

    def policy_spec(self, batch_shape: tuple, device, dtype):
        return OneHot(self.dim, shape=(*batch_shape, self.dim), device=device)


def make_qnet(spec: NetworkSpec | None = None, num_actions: int = 45) -> QValueActor:
    """Q(s, .) over the discrete actions, greedy action as one-hot ``action``."""
    net = NavigationNet(num_actions, spec)
    return QValueActor(
        net, in_keys=observation_keys(spec), spec=OneHot(num_actions), action_space="one_hot"
    )


def make_sddqn_loss(qnet: QValueActor, gamma: float = 0.975) -> DQNLoss:
    """Double-DQN loss with the semi-Markov target r + gamma^tau Q_target(s', argmax Q(s', .))."""
    loss = DQNLoss(
        qnet, action_space="one_hot", delay_value=True, double_dqn=True, loss_function="smooth_l1"
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
    loss.value_estimator.set_keys(steps_to_next_obs=DURATION_KEY)
    return loss
