"""What every trainer shares: the settings of a run, its folder and config.json, the record in
its checkpoints, the progress bar, and the bookkeeping after each epoch (validation, best.pt,
logging, periodic last.pt, the wall-time stop).

Each trainer's config (:class:`~afst_rl.training.ppo.PPOConfig`,
:class:`~afst_rl.training.dqn.DQNConfig`) extends :class:`TrainConfig` with its own settings.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import torch
from tqdm import tqdm

from afst_rl.episodes import EvalSummary, run_episodes
from afst_rl.modules import NetworkSpec
from afst_rl.training.collect import COLLECTORS
from afst_rl.training.factory import ActionConfig, make_env
from afst_rl.training.seeding import seed_everything


@dataclass
class TrainConfig:
    """Settings every trainer shares (units in comments). See conf/ for the presets."""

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
    ray_address: str | None = None  # collector=ray: None = local cluster, "auto", "host:port"
    action: ActionConfig = field(default_factory=ActionConfig)
    # returns
    gamma: float = 0.975  # per second for SMDP targets, per decision for gae
    reward_scale: float = 0.01  # rewards are multiplied by this for learning only
    # budget and updates
    frames_per_batch: int = 4096  # decisions per epoch
    total_frames: int = 3_000_000
    max_wall_time: float | None = None  # [s] stop (and checkpoint) after this much training
    max_grad_norm: float = 1.0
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
        if self.collector not in COLLECTORS:
            raise ValueError(f"collector must be one of {COLLECTORS}, got {self.collector!r}")
        positive_integers(self, "num_envs", "workers", "frames_per_batch", "total_frames")
        if self.frames_per_batch % (self.num_envs * self.workers):
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of num_envs * workers "
                f"({self.num_envs} * {self.workers})"
            )
        if not 0 < self.gamma <= 1:
            raise ValueError(f"need 0 < gamma <= 1, got gamma={self.gamma}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["network"] = self.network.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict):
        """The config of ``d``'s entries that this class knows (others, e.g. the other trainer's
        settings in a stored config.json, are ignored)."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})


def positive_integers(cfg, *names: str) -> None:
    """Raise ValueError unless each named setting of ``cfg`` is an integer >= 1."""
    for name in names:
        value = getattr(cfg, name)
        if not (isinstance(value, int) and value >= 1):
            raise ValueError(f"{name} must be a positive integer, got {value!r}")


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


def evaluate_validation(cfg: TrainConfig, policy) -> EvalSummary:
    """Success on the fixed sparse validation set (episodes 0..E-1 of seed ``eval_seed``)."""
    env = make_env(
        cfg.scenario,
        num_envs=min(cfg.eval_episodes, 100),
        seed=cfg.eval_seed,
        mode=cfg.mode,
        action=cfg.action,
        track_return=False,
    )
    return run_episodes(env, policy, cfg.eval_episodes)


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
