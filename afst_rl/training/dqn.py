"""SDDQN training: epsilon-greedy collection -> replay buffer -> semi-Markov double-DQN updates.

The same epoch skeleton, run folder, logs and checkpoints as PPO (:mod:`afst_rl.training.loop`,
:mod:`afst_rl.training.run`), with :class:`DQNLearner` plugged in; its own
config, :class:`DQNConfig`. A checkpoint holds the Q and target networks, the optimizer and the
counters (epsilon follows the decisions); a resume starts with an empty replay buffer, since
50,000 transitions of two local maps each are about 1 GB, and collects ``4 x batch_size``
transitions (:data:`WARMUP_BATCHES`) before its first update.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.modules import EGreedyModule
from torchrl.objectives import SoftUpdate

from afst_rl import keys
from afst_rl.baselines.sddqn import make_qnet, make_sddqn_loss
from afst_rl.bounds import POSITIVE, POSITIVE_INT, PROBABILITY, number, setting
from afst_rl.checkpoint import CheckpointError, load_optimizer, load_state
from afst_rl.modules.precision import set_precision
from afst_rl.training.collect import batch_stats
from afst_rl.training.loop import run_training
from afst_rl.training.run import TrainConfig, init_checkpoint

WARMUP_BATCHES = 4  # the replay buffer holds this many batches before the first update


@dataclass
class DQNConfig(TrainConfig):
    """An SDDQN run: the shared :class:`TrainConfig` plus the replay, epsilon and target settings."""

    algorithm: str = "dqn"
    replay_size: int = setting(50_000, POSITIVE_INT)  # transitions
    batch_size: int = setting(256, POSITIVE_INT)
    updates_per_batch: int = setting(16, POSITIVE_INT)  # gradient steps per collected batch
    q_lr: float = setting(3e-4, POSITIVE)
    eps_init: float = setting(1.0, PROBABILITY)
    eps_end: float = setting(0.05, PROBABILITY)
    eps_frames: int = setting(400_000, POSITIVE_INT)  # decisions over which epsilon anneals
    # soft target update rate per gradient step
    target_tau: float = setting(0.005, number(0, 1))

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.algorithm != "dqn":
            raise ValueError(
                f"DQNConfig is for algorithm='dqn', got {self.algorithm!r} (PPO: PPOConfig)"
            )
        warmup = WARMUP_BATCHES * self.batch_size
        for key, value in (("replay_size", self.replay_size), ("total_frames", self.total_frames)):
            if value < warmup:
                raise ValueError(
                    f"{key}={value} is below {WARMUP_BATCHES} x batch_size = {warmup}: SDDQN "
                    f"fills its replay buffer with {warmup} transitions before its first "
                    f"update, so no gradient step would ever run; raise {key} to >= {warmup} "
                    f"or lower batch_size"
                )


def build_qnet(cfg: DQNConfig):
    """The Q network over the discrete action table (its greedy action is the policy)."""
    return make_qnet(cfg.network, cfg.action.dim)


class DQNLearner:
    """SDDQN's part of the epoch (:class:`~afst_rl.training.loop.Learner`): the Q network and
    its target, epsilon-greedy collection, the replay buffer and the double-DQN updates."""

    def __init__(self, cfg: DQNConfig) -> None:
        self.cfg = cfg
        # the precision covers collection and the loss's Q and target networks
        self.qnet = set_precision(build_qnet(cfg), cfg.precision)
        self.loss_module = make_sddqn_loss(self.qnet, cfg.gamma)
        self.target_update = SoftUpdate(self.loss_module, tau=cfg.target_tau)
        self.optimizer = torch.optim.Adam(
            self.loss_module.value_network_params.parameters(), lr=cfg.q_lr
        )
        self.greedy = EGreedyModule(
            self.qnet.spec,
            eps_init=cfg.eps_init,
            eps_end=cfg.eps_end,
            annealing_num_steps=cfg.eps_frames,
        )
        self.acting = TensorDictSequential(self.qnet, self.greedy)
        self.policy = self.qnet
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(cfg.replay_size), batch_size=cfg.batch_size
        )
        if cfg.init_from and not cfg.resume:  # fine-tuning: the weights (target = online)
            load_state(self.qnet, init_checkpoint(cfg)["policy"], "Q", cfg.init_from)
            self.loss_module.target_value_network_params.data.update_(
                self.loss_module.value_network_params.data
            )

    def load(self, ckpt: dict) -> None:
        cfg, loss_module = self.cfg, self.loss_module
        load_state(self.qnet, ckpt["policy"], "Q", cfg.resume)
        target = ckpt.get("q_target")  # checkpoints before it was saved: the online weights
        if target is not None and set(target) != set(ckpt["policy"]):
            raise CheckpointError(
                f"checkpoint {cfg.resume}: its target network's entries differ from its Q "
                "network's; the file is not an SDDQN checkpoint written by afst-train"
            )
        target = (
            TensorDict(target).unflatten_keys(".")
            if target
            else loss_module.value_network_params.data
        )
        loss_module.target_value_network_params.data.update_(target)
        load_optimizer(self.optimizer, ckpt["q_opt"], cfg.q_lr)
        self.greedy.step(ckpt["counters"]["frames"])

    def state(self) -> dict:
        target = self.loss_module.target_value_network_params.data.flatten_keys(".")
        return {
            "policy": self.qnet.state_dict(),
            "q_opt": self.optimizer.state_dict(),
            "q_target": target.to_dict(),
        }

    def learn(self, data) -> dict:
        cfg = self.cfg
        stats = batch_stats(data)
        data[keys.NEXT, keys.REWARD] = data[keys.NEXT, keys.REWARD] * cfg.reward_scale
        flat = data.reshape(-1)
        self.buffer.extend(flat.exclude("episode_reward", (keys.NEXT, "episode_reward")).cpu())
        loss_value = math.nan
        if len(self.buffer) >= cfg.batch_size * WARMUP_BATCHES:
            for _ in range(cfg.updates_per_batch):
                sample = self.buffer.sample()
                loss = self.loss_module(sample)["loss"]
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.max_grad_norm is not None:
                    torch.nn.utils.clip_grad_norm_(
                        self.loss_module.value_network_params.parameters(), cfg.max_grad_norm
                    )
                self.optimizer.step()
                self.target_update.step()
                loss_value = float(loss.detach())
        self.greedy.step(flat.numel())
        return {**stats, "loss": loss_value, "epsilon": float(self.greedy.eps)}

    def postfix(self, metrics: dict) -> dict:
        return {
            "sr": f"{metrics.get('success_rate', float('nan')):.2f}",
            "eps": f"{metrics['epsilon']:.2f}",
        }


def train_dqn(cfg: DQNConfig, on_epoch: Callable[[dict], None] | None = None) -> dict:
    """Train SDDQN; same run-directory layout, logs and checkpoints as PPO (``on_epoch`` as
    :func:`~afst_rl.training.ppo.train_ppo`'s)."""
    return run_training(cfg, DQNLearner, on_epoch)
