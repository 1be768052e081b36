"""The epoch skeleton every trainer shares: collect -> learn -> log -> validate -> checkpoint.

A trainer (:class:`~afst_rl.training.ppo.PPOLearner`, :class:`~afst_rl.training.dqn.DQNLearner`)
plugs in what is its own (:class:`Learner`): the modules that act, what its checkpoints hold,
and its learn step on one collected batch. :func:`run_epochs` does the rest, the same for both:
the resume of the counters, the collector, timing, progress bar, validation, best.pt, logs,
periodic and final last.pt, and the stops (decision budget, patience, wall time).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from torch import nn

from afst_rl.checkpoint import load_checkpoint, save_checkpoint, weights_only
from afst_rl.training.collect import make_collector
from afst_rl.training.logging import make_logger
from afst_rl.training.run import (
    TrainConfig,
    end_epoch,
    new_counters,
    progress_bar,
    run_record,
    start_run,
    stop_reason,
)
from afst_rl.training.run_lock import run_lock


class Learner(Protocol):
    """What one algorithm brings to :func:`run_epochs`."""

    acting: nn.Module  # what the collector runs (the actor; SDDQN: Q network + epsilon-greedy)
    policy: nn.Module  # what validation runs and best.pt rebuilds (the actor; the Q network)

    def load(self, ckpt: dict) -> None:
        """Take the weights, optimiser states and the like of a checkpoint being resumed."""

    def state(self) -> dict:
        """The checkpoint entries of the learner (weights, optimiser states, ...)."""

    def learn(self, data) -> dict:
        """Learn from one collected batch (TensorDict [N, T]); return its metrics."""

    def postfix(self, metrics: dict) -> dict:
        """The progress bar's entries for an epoch's metrics."""


def run_training(
    cfg: TrainConfig,
    make_learner: Callable[[TrainConfig], Learner],
    on_epoch: Callable[[dict], None] | None = None,
) -> dict:
    """A trainer's whole run: hold the run folder (:func:`~afst_rl.training.run_lock.run_lock`;
    :func:`~afst_rl.training.train.train` holds it already), set it up (``start_run``), build
    the learner and run its epochs; returns the final metrics."""
    with run_lock(cfg.run_dir):
        run_dir = start_run(cfg)
        return run_epochs(cfg, run_dir, make_learner(cfg), on_epoch)


def run_epochs(
    cfg: TrainConfig,
    run_dir: Path,
    learner: Learner,
    on_epoch: Callable[[dict], None] | None = None,
) -> dict:
    """Train ``learner`` until the run stops; returns the final counters and metrics.

    Args:
        cfg: the run's settings (``start_run`` has set up ``run_dir`` and seeded).
        run_dir: the run's folder.
        learner: the algorithm's modules, checkpoint entries and learn step.
        on_epoch: called with each epoch's metrics (the learner's, plus ``decisions_per_s``,
            ``collect_s`` and ``learn_s`` [s], ``frames`` and ``wall_time``) before validation.

    A KeyboardInterrupt (Ctrl-C) in the epochs propagates with ``epoch`` set on it: the epoch
    it stopped (afst-train's interrupt line names it).
    """
    counters = new_counters()
    if cfg.resume:
        ckpt = load_checkpoint(cfg.resume)
        learner.load(ckpt)
        counters.update(ckpt["counters"])

    record = run_record(cfg)  # once: the map / tasks hashes of the files the run began on

    def checkpoint(name: str, extra: dict | None = None, weights: bool = False) -> Path:
        """Save ``run_dir/name``; ``weights``: without the optimisers' states (a snapshot)."""
        payload = {**record, **learner.state(), "counters": dict(counters)}
        payload = {**payload, **(extra or {})}
        return save_checkpoint(run_dir / name, weights_only(payload) if weights else payload)

    if stop_reason(cfg, counters) is not None:
        return counters
    remaining = cfg.total_frames - counters["frames"]
    logger = make_logger(cfg.logger, run_dir)
    collector = make_collector(cfg, learner.acting, remaining)
    bar = progress_bar(cfg, counters)
    wall_start = time.perf_counter() - counters["wall_time"]
    metrics: dict = {}
    current = counters["epoch"] + 1  # the epoch being collected, learnt or booked
    try:
        epoch_start = time.perf_counter()
        for data in collector:
            collected = time.perf_counter()
            decisions = data.numel()
            metrics = learner.learn(data)
            collector.update_policy_weights_()
            updated = time.perf_counter()

            counters["epoch"] += 1
            counters["frames"] += decisions
            counters["wall_time"] = updated - wall_start
            metrics.update(
                decisions_per_s=decisions / (updated - epoch_start),
                collect_s=collected - epoch_start,
                learn_s=updated - collected,
                frames=counters["frames"],
                wall_time=counters["wall_time"],
            )
            if on_epoch is not None:
                on_epoch(metrics)
            postfix = {"ep": counters["epoch"], **learner.postfix(metrics)}
            if end_epoch(
                cfg, learner.policy, counters, metrics, checkpoint, logger, bar, decisions, postfix
            ):
                break
            current = counters["epoch"] + 1
            epoch_start = time.perf_counter()
    except KeyboardInterrupt as err:
        err.epoch = current
        raise
    finally:
        collector.shutdown()
        bar.close()
    checkpoint("last.pt")
    return {**counters, **metrics}
