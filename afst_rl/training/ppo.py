"""AFST training (paper Alg. 1): collect in parallel -> EGAE -> PPO policy / value updates.

Reads top to bottom like CleanRL's ppo_continuous_action.py: config -> networks -> loop. The
pieces shared with SDDQN (run folder, collector, epoch bookkeeping) live in
:mod:`afst_rl.training.run` and :mod:`afst_rl.training.collect`. Library code takes a plain
:class:`PPOConfig`; the Hydra CLI builds it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from torchrl.objectives import ClipPPOLoss

from afst_rl import keys
from afst_rl.modules import make_actor, make_value
from afst_rl.objectives import ESTIMATORS, make_estimator
from afst_rl.training.checkpoint import load_checkpoint, load_state, save_checkpoint
from afst_rl.training.collect import batch_stats, make_collector
from afst_rl.training.logging import make_logger
from afst_rl.training.run import (
    TrainConfig,
    end_epoch,
    positive_integers,
    progress_bar,
    run_record,
    start_run,
)


@dataclass
class PPOConfig(TrainConfig):
    """A PPO run: the shared :class:`TrainConfig` plus the policy, advantage and PPO settings."""

    algorithm: str = "ppo"
    # policy at initialisation
    init_loc: list[float] | None = None  # raw-action mean at initialisation
    init_log_std: float = -0.5
    # advantage
    estimator: str = "egae"  # egae | td0 | gae
    lmbda: float = 0.95
    # PPO
    policy_lr: float = 3e-4
    value_lr: float = 1e-3
    policy_iters: int = 3  # passes over the batch per epoch
    value_iters: int = 3
    minibatch_size: int = 1024  # 0 = full batch
    clip_epsilon: float = 0.2
    entropy_coeff: float = 0.0
    normalize_advantage: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.algorithm != "ppo":
            raise ValueError(
                f"PPOConfig is for algorithm='ppo', got {self.algorithm!r} (SDDQN: DQNConfig)"
            )
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        positive_integers(self, "policy_iters", "value_iters")
        if not 0 <= self.lmbda <= 1:
            raise ValueError(f"need 0 <= lmbda <= 1, got lmbda={self.lmbda}")


def build_networks(cfg: PPOConfig):
    """(actor, value): the Gaussian policy and the value network of a config."""
    actor = make_actor(
        cfg.action.dim, cfg.network, cfg.init_log_std, cfg.init_loc or cfg.action.initial_loc()
    )
    value = make_value(cfg.network)
    return actor, value


def policy_log_std(actor) -> float:
    """Mean log-std of the Gaussian policy (its state-independent scale parameter)."""
    for name, p in actor.named_parameters():
        if "scale" in name:
            return float(p.detach().mean())
    return math.nan


def _update(optimizer, loss, params, max_norm) -> float:
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(params, max_norm)
    optimizer.step()
    return float(norm)


def train_ppo(cfg: PPOConfig) -> dict:
    """Train and return the final metrics. Writes config.json, checkpoints and logs to run_dir."""
    run_dir = start_run(cfg)

    actor, value = build_networks(cfg)
    loss_module = ClipPPOLoss(
        actor,
        value,
        clip_epsilon=cfg.clip_epsilon,
        entropy_coeff=cfg.entropy_coeff,
        normalize_advantage=cfg.normalize_advantage,
        critic_coeff=1.0,
        loss_critic_type="smooth_l1",
    )
    advantage = make_estimator(cfg.estimator, value, cfg.gamma, cfg.lmbda)
    policy_params = list(actor.parameters())
    value_params = list(value.parameters())
    policy_opt = torch.optim.Adam(policy_params, lr=cfg.policy_lr)
    value_opt = torch.optim.Adam(value_params, lr=cfg.value_lr)

    counters = {"epoch": 0, "frames": 0, "wall_time": 0.0, "best_success": -1.0}
    if cfg.resume:
        ckpt = load_checkpoint(cfg.resume)
        load_state(actor, ckpt["policy"], "policy", cfg.resume)
        load_state(value, ckpt["value"], "value", cfg.resume)
        policy_opt.load_state_dict(ckpt["policy_opt"])
        value_opt.load_state_dict(ckpt["value_opt"])
        counters.update(ckpt["counters"])
        torch.manual_seed(cfg.seed + counters["epoch"])

    def checkpoint(name: str, extra: dict | None = None) -> Path:
        return save_checkpoint(
            run_dir / name,
            {
                **run_record(cfg),
                "policy": actor.state_dict(),
                "value": value.state_dict(),
                "policy_opt": policy_opt.state_dict(),
                "value_opt": value_opt.state_dict(),
                "counters": dict(counters),
                **(extra or {}),
            },
        )

    remaining = cfg.total_frames - counters["frames"]
    if remaining <= 0:
        return counters
    logger = make_logger(cfg.logger, run_dir)
    collector = make_collector(cfg, actor, remaining)
    bar = progress_bar(cfg, counters)
    wall_start = time.perf_counter() - counters["wall_time"]
    metrics: dict = {}
    try:
        epoch_start = time.perf_counter()
        for data in collector:
            collect_time = time.perf_counter() - epoch_start
            stats = batch_stats(data)
            data[keys.NEXT, keys.REWARD] = data[keys.NEXT, keys.REWARD] * cfg.reward_scale
            # EGAE over [envs, time]: the collector returns [N, T] (workers stacked on dim 0).
            data = data.reshape(-1, cfg.frames_per_batch // (cfg.num_envs * cfg.workers))
            with torch.no_grad():
                advantage(data)
            flat = data.reshape(-1)
            mb = cfg.minibatch_size or flat.numel()
            learn_start = time.perf_counter()
            for _ in range(cfg.policy_iters):
                for idx in torch.randperm(flat.numel()).split(mb):
                    out = loss_module(flat[idx])
                    policy_loss = out["loss_objective"] + out.get("loss_entropy", torch.zeros(()))
                    grad_norm = _update(policy_opt, policy_loss, policy_params, cfg.max_grad_norm)
            for _ in range(cfg.value_iters):
                for idx in torch.randperm(flat.numel()).split(mb):
                    critic_loss = loss_module.loss_critic(flat[idx])
                    critic_loss = critic_loss[0] if isinstance(critic_loss, tuple) else critic_loss
                    _update(value_opt, critic_loss.mean(), value_params, cfg.max_grad_norm)
            collector.update_policy_weights_()
            learn_time = time.perf_counter() - learn_start

            counters["epoch"] += 1
            counters["frames"] += flat.numel()
            counters["wall_time"] = time.perf_counter() - wall_start
            metrics = {
                **stats,
                "policy_loss": float(out["loss_objective"].detach()),
                "value_loss": float(critic_loss.detach().mean()),
                "grad_norm": grad_norm,
                "log_std": policy_log_std(actor),
                "decisions_per_s": flat.numel() / (collect_time + learn_time),
                "collect_s": collect_time,
                "learn_s": learn_time,
                "frames": counters["frames"],
                "wall_time": counters["wall_time"],
            }
            postfix = {
                "ep": counters["epoch"],
                "sr": f"{stats.get('success_rate', float('nan')):.2f}",
                "d": f"{stats['mean_duration']:.2f}",
                "dps": f"{metrics['decisions_per_s']:.0f}",
            }
            if end_epoch(
                cfg, actor, counters, metrics, checkpoint, logger, bar, flat.numel(), postfix
            ):
                break
            epoch_start = time.perf_counter()
    finally:
        collector.shutdown()
        bar.close()
    checkpoint("last.pt")
    return {**counters, **metrics}
