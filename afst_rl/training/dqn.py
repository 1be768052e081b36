"""SDDQN training: epsilon-greedy collection -> replay buffer -> semi-Markov double-DQN updates.

Same run folder, collector, logs and checkpoints as PPO (:mod:`afst_rl.training.run`); its own
config, :class:`DQNConfig`. A checkpoint holds the Q and target networks, the optimizer and the
counters (epsilon follows the decisions); a resume starts with an empty replay buffer, since
50,000 transitions of two local maps each are about 1 GB, and collects ``4 x batch_size``
transitions before its first update.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.modules import EGreedyModule
from torchrl.objectives import SoftUpdate

from afst_rl import keys
from afst_rl.baselines.sddqn import make_qnet, make_sddqn_loss
from afst_rl.modules.precision import set_precision
from afst_rl.training.checkpoint import (
    CheckpointError,
    load_checkpoint,
    load_optimizer,
    load_state,
    save_checkpoint,
)
from afst_rl.training.collect import batch_stats, make_collector
from afst_rl.training.logging import make_logger
from afst_rl.training.run import (
    TrainConfig,
    end_epoch,
    init_checkpoint,
    new_counters,
    positive_integers,
    progress_bar,
    run_record,
    start_run,
    stop_reason,
)


@dataclass
class DQNConfig(TrainConfig):
    """An SDDQN run: the shared :class:`TrainConfig` plus the replay, epsilon and target settings."""

    algorithm: str = "dqn"
    replay_size: int = 50_000  # transitions
    batch_size: int = 256
    updates_per_batch: int = 16  # gradient steps per collected batch
    q_lr: float = 3e-4
    eps_init: float = 1.0
    eps_end: float = 0.05
    eps_frames: int = 400_000  # decisions over which epsilon anneals
    target_tau: float = 0.005  # soft target update rate per gradient step

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.algorithm != "dqn":
            raise ValueError(
                f"DQNConfig is for algorithm='dqn', got {self.algorithm!r} (PPO: PPOConfig)"
            )
        positive_integers(self, "replay_size", "batch_size", "updates_per_batch")


def build_qnet(cfg: DQNConfig):
    """The Q network over the discrete action table (its greedy action is the policy)."""
    return make_qnet(cfg.network, cfg.action.dim)


def train_dqn(cfg: DQNConfig) -> dict:
    """Train SDDQN; same run-directory layout, logs and checkpoints as PPO."""
    run_dir = start_run(cfg)

    qnet = set_precision(build_qnet(cfg), cfg.precision)  # collection and the loss's Q and target
    loss_module = make_sddqn_loss(qnet, cfg.gamma)
    target_update = SoftUpdate(loss_module, tau=cfg.target_tau)
    optimizer = torch.optim.Adam(loss_module.value_network_params.parameters(), lr=cfg.q_lr)
    greedy = EGreedyModule(
        qnet.spec, eps_init=cfg.eps_init, eps_end=cfg.eps_end, annealing_num_steps=cfg.eps_frames
    )
    explore = TensorDictSequential(qnet, greedy)
    buffer = ReplayBuffer(storage=LazyTensorStorage(cfg.replay_size), batch_size=cfg.batch_size)

    counters = new_counters()
    if cfg.init_from and not cfg.resume:  # fine-tuning: the weights (target = online), no state
        load_state(qnet, init_checkpoint(cfg)["policy"], "Q", cfg.init_from)
        loss_module.target_value_network_params.data.update_(loss_module.value_network_params.data)
    if cfg.resume:
        ckpt = load_checkpoint(cfg.resume)
        load_state(qnet, ckpt["policy"], "Q", cfg.resume)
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
        load_optimizer(optimizer, ckpt["q_opt"], cfg.q_lr)
        counters.update(ckpt["counters"])
        greedy.step(counters["frames"])

    def checkpoint(name: str, extra: dict | None = None) -> Path:
        return save_checkpoint(
            run_dir / name,
            {
                **run_record(cfg),
                "policy": qnet.state_dict(),
                "q_opt": optimizer.state_dict(),
                "q_target": loss_module.target_value_network_params.data.flatten_keys(
                    "."
                ).to_dict(),
                "counters": dict(counters),
                **(extra or {}),
            },
        )

    remaining = cfg.total_frames - counters["frames"]
    if stop_reason(cfg, counters) is not None:
        return counters
    logger = make_logger(cfg.logger, run_dir)
    collector = make_collector(cfg, explore, remaining)
    bar = progress_bar(cfg, counters)
    wall_start = time.perf_counter() - counters["wall_time"]
    metrics: dict = {}
    try:
        epoch_start = time.perf_counter()
        for data in collector:
            collect_time = time.perf_counter() - epoch_start
            stats = batch_stats(data)
            data[keys.NEXT, keys.REWARD] = data[keys.NEXT, keys.REWARD] * cfg.reward_scale
            flat = data.reshape(-1)
            buffer.extend(flat.exclude("episode_reward", (keys.NEXT, "episode_reward")).cpu())
            learn_start = time.perf_counter()
            loss_value = math.nan
            if len(buffer) >= cfg.batch_size * 4:
                for _ in range(cfg.updates_per_batch):
                    sample = buffer.sample()
                    loss = loss_module(sample)["loss"]
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(
                        loss_module.value_network_params.parameters(), cfg.max_grad_norm
                    )
                    optimizer.step()
                    target_update.step()
                    loss_value = float(loss.detach())
            greedy.step(flat.numel())
            collector.update_policy_weights_()
            learn_time = time.perf_counter() - learn_start

            counters["epoch"] += 1
            counters["frames"] += flat.numel()
            counters["wall_time"] = time.perf_counter() - wall_start
            metrics = {
                **stats,
                "loss": loss_value,
                "epsilon": float(greedy.eps),
                "decisions_per_s": flat.numel() / (collect_time + learn_time),
                "frames": counters["frames"],
                "wall_time": counters["wall_time"],
            }
            postfix = {
                "ep": counters["epoch"],
                "sr": f"{stats.get('success_rate', float('nan')):.2f}",
                "eps": f"{float(greedy.eps):.2f}",
            }
            if end_epoch(
                cfg, qnet, counters, metrics, checkpoint, logger, bar, flat.numel(), postfix
            ):
                break
            epoch_start = time.perf_counter()
    finally:
        collector.shutdown()
        bar.close()
    checkpoint("last.pt")
    return {**counters, **metrics}
