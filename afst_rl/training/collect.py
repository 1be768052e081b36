"""Collection: the TorchRL collector over the training envs, and the outcomes in one batch."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

from torchrl.collectors import Collector, MultiSyncCollector

from afst_rl import keys
from afst_rl.training.factory import make_env

if TYPE_CHECKING:
    from afst_rl.training.run import TrainConfig

COLLECTORS = ("sync", "multisync", "ray")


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
