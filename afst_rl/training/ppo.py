"""AFST training (paper Alg. 1): collect in parallel -> EGAE -> PPO policy / value updates.

Reads top to bottom like CleanRL's ppo_continuous_action.py: config -> envs -> networks -> loop.
Library code takes a plain :class:`TrainConfig`; the Hydra CLI builds it.
"""

from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import torch
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.objectives import ClipPPOLoss
from tqdm import tqdm

from afst_rl import keys
from afst_rl.evaluation.runner import EvalSummary, run_episodes
from afst_rl.modules import NetworkSpec, make_actor, make_value
from afst_rl.objectives import ESTIMATORS, make_estimator
from afst_rl.training.checkpoint import load_checkpoint, load_state, save_checkpoint
from afst_rl.training.factory import ActionConfig, make_env
from afst_rl.training.logging import make_logger
from afst_rl.training.seeding import seed_everything

COLLECTORS = ("sync", "multisync", "ray")


@dataclass
class TrainConfig:
    """Every setting of a training run (units in comments). See conf/ for the presets."""

    method: str = "afst"
    ablation: str = "none"
    algorithm: str = "ppo"  # ppo | dqn (SDDQN)
    seed: int = 0
    run_dir: str = "runs/afst"
    # environment
    scenario: str = "sparse"
    mode: str = "mode1"
    num_envs: int = 128  # robots per worker
    workers: int = 1  # collector processes (1 = in-process)
    collector: str = "sync"  # sync | multisync | ray
    # action pipeline
    action: ActionConfig = field(default_factory=ActionConfig)
    init_loc: list[float] | None = None  # raw-action mean at initialisation
    init_log_std: float = -0.5
    # advantage
    estimator: str = "egae"  # egae | td0 | gae
    gamma: float = 0.975  # per second for egae/td0, per decision for gae
    lmbda: float = 0.95
    reward_scale: float = 0.01  # rewards are multiplied by this for learning only
    # PPO
    frames_per_batch: int = 4096  # decisions per epoch
    total_frames: int = 3_000_000
    max_wall_time: float | None = None  # [s] stop (and checkpoint) after this much training
    policy_lr: float = 3e-4
    value_lr: float = 1e-3
    policy_iters: int = 3  # passes over the batch per epoch
    value_iters: int = 3
    minibatch_size: int = 1024  # 0 = full batch
    clip_epsilon: float = 0.2
    entropy_coeff: float = 0.0
    max_grad_norm: float = 1.0
    normalize_advantage: bool = True
    # DQN (SDDQN baseline)
    replay_size: int = 50_000  # transitions
    batch_size: int = 256
    updates_per_batch: int = 16
    q_lr: float = 3e-4
    eps_init: float = 1.0
    eps_end: float = 0.05
    eps_frames: int = 400_000  # decisions over which epsilon anneals
    target_tau: float = 0.005  # soft target update rate per gradient step
    # network
    network: NetworkSpec = field(default_factory=NetworkSpec)
    # evaluation, logging, checkpoints
    eval_every: int = 10  # epochs
    eval_episodes: int = 100
    eval_seed: int = 10_000
    checkpoint_every: int = 5  # epochs
    logger: str = "csv"  # csv | tensorboard
    resume: str | None = None
    threads: int = 0  # torch threads in the learner (0 = torch default)
    progress: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.action, dict):
            self.action = ActionConfig(**self.action)
        if isinstance(self.network, dict):
            self.network = NetworkSpec.from_dict(self.network)
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        if self.algorithm not in ("ppo", "dqn"):
            raise ValueError(f"algorithm must be 'ppo' or 'dqn', got {self.algorithm!r}")
        if self.collector not in COLLECTORS:
            raise ValueError(f"collector must be one of {COLLECTORS}, got {self.collector!r}")
        for name in (
            "num_envs",
            "workers",
            "frames_per_batch",
            "total_frames",
            "policy_iters",
            "value_iters",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.frames_per_batch % (self.num_envs * self.workers):
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of num_envs * workers "
                f"({self.num_envs} * {self.workers})"
            )
        if not 0 < self.gamma <= 1 or not 0 <= self.lmbda <= 1:
            raise ValueError(
                f"need 0 < gamma <= 1 and 0 <= lmbda <= 1, got gamma={self.gamma}, lmbda={self.lmbda}"
            )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["network"] = self.network.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})


# ----------------------------------------------------------------------------------- builders
def build_networks(cfg: TrainConfig):
    """(actor, value) for a config; for DQN (q_network, None)."""
    if cfg.algorithm == "dqn":
        from afst_rl.baselines.sddqn import make_qnet

        return make_qnet(cfg.network, cfg.action.dim), None
    actor = make_actor(
        cfg.action.dim, cfg.network, cfg.init_log_std, cfg.init_loc or cfg.action.initial_loc()
    )
    value = make_value(cfg.network)
    return actor, value


def _env_factory(cfg: TrainConfig, worker: int):
    return functools.partial(
        make_env,
        scenario=cfg.scenario,
        num_envs=cfg.num_envs,
        seed=cfg.seed * 1000 + worker,
        mode=cfg.mode,
        action=cfg.action,
    )


def make_collector(cfg: TrainConfig, actor, total_frames: int):
    """Collector (W = 1, in-process), MultiSyncCollector (DPPO workers) or Ray collector."""
    common = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        auto_register_policy_transforms=False,
    )
    if cfg.collector == "sync" or (cfg.collector == "multisync" and cfg.workers == 1):
        return Collector(_env_factory(cfg, 0)(), actor, **common)
    factories = [_env_factory(cfg, w) for w in range(cfg.workers)]
    if cfg.collector == "multisync":
        return MultiSyncCollector(factories, actor, cat_results=0, **common)
    try:
        from torchrl.collectors.distributed import RayCollector
    except ImportError as err:  # pragma: no cover - optional extra
        raise ImportError("collector=ray needs the ray extra: pip install -e '.[ray]'") from err
    common.pop("auto_register_policy_transforms")
    return RayCollector(factories, actor, num_collectors=cfg.workers, sync=True, **common)


def evaluate_validation(cfg: TrainConfig, actor) -> EvalSummary:
    """Success on the fixed sparse validation set (episodes 0..E-1 of seed ``eval_seed``)."""
    env = make_env(
        cfg.scenario,
        num_envs=min(cfg.eval_episodes, 100),
        seed=cfg.eval_seed,
        mode=cfg.mode,
        action=cfg.action,
        track_return=False,
    )
    return run_episodes(env, actor, cfg.eval_episodes)


# ----------------------------------------------------------------------------------- loop
def batch_stats(data) -> dict:
    """Episode outcomes and durations in one collected batch."""
    nxt = data[keys.NEXT]
    done = nxt[keys.DONE].squeeze(-1)
    ended = int(done.sum())
    stats = {
        "mean_duration": float(nxt[keys.DURATION].mean()),
        "episodes": ended,
    }
    if ended:
        stats.update(
            success_rate=float(nxt[keys.ARRIVAL].squeeze(-1)[done].float().mean()),
            collision_rate=float(nxt[keys.COLLISION].squeeze(-1)[done].float().mean()),
            timeout_rate=float(nxt[keys.TRUNCATED].squeeze(-1)[done].float().mean()),
            episode_return=float(nxt["episode_reward"].squeeze(-1)[done].mean()),
            episode_decisions=float(nxt[keys.DECISIONS].squeeze(-1)[done].float().mean()),
        )
    return stats


def start_run(cfg: TrainConfig) -> Path:
    """Seed, set threads, create the run directory and save the resolved config.json in it."""
    seed_everything(cfg.seed)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    return run_dir


def run_record(cfg: TrainConfig) -> dict:
    """Checkpoint entries that describe the run: architecture (checked on load) and config."""
    arch = {"method": cfg.method, "action_dim": cfg.action.dim, "network": cfg.network.to_dict()}
    return {"arch": arch, "config": cfg.to_dict()}


def progress_bar(cfg: TrainConfig, counters: dict) -> tqdm:
    """tqdm over decisions with ETA, resuming at the checkpoint's counter."""
    return tqdm(
        total=cfg.total_frames,
        initial=counters["frames"],
        unit="dec",
        disable=not cfg.progress,
        dynamic_ncols=True,
    )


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


def train(cfg: TrainConfig) -> dict:
    """Train and return the final metrics. Writes config.json, checkpoints and logs to run_dir."""
    if cfg.algorithm == "dqn":
        from afst_rl.training.dqn import train_dqn

        return train_dqn(cfg)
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


def end_epoch(
    cfg: TrainConfig,
    policy,
    counters: dict,
    metrics: dict,
    checkpoint,
    logger,
    bar,
    frames: int,
    postfix: dict,
) -> bool:
    """Book-keeping after an epoch's update, shared by the PPO and SDDQN loops: validation (and
    best.pt), scalar logging, progress bar and JSON line, periodic last.pt. ``metrics`` gains the
    validation entries. Returns True when ``max_wall_time`` is used up."""
    if counters["epoch"] % cfg.eval_every == 0:
        summary = evaluate_validation(cfg, policy)
        metrics.update(
            val_success_rate=summary.success_rate,
            val_collision_rate=summary.collision_rate,
            val_reach_time=summary.reach_time,
        )
        if summary.success_rate > counters["best_success"]:
            counters["best_success"] = summary.success_rate
            checkpoint("best.pt", {"validation": asdict_summary(summary)})
    for k, v in metrics.items():
        if isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v)):
            logger.log_scalar(k, v, step=counters["frames"])
    bar.update(frames)
    bar.set_postfix(**postfix, val=f"{metrics.get('val_success_rate', float('nan')):.2f}")
    if not cfg.progress or counters["epoch"] % 10 == 0:
        line = {k: round(v, 4) if isinstance(v, float) else v for k, v in metrics.items()}
        print(json.dumps({"epoch": counters["epoch"], **line}), flush=True)
    if counters["epoch"] % cfg.checkpoint_every == 0:
        checkpoint("last.pt")
    return cfg.max_wall_time is not None and counters["wall_time"] >= cfg.max_wall_time


def asdict_summary(summary: EvalSummary) -> dict:
    """EvalSummary -> plain dict without the per-episode records (checkpoint-safe)."""
    return {k: v for k, v in asdict(summary).items() if k != "records"}
