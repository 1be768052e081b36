"""Collection: the TorchRL collector over the training envs, and the outcomes in one batch."""

from __future__ import annotations

import copy
import functools
import itertools
from typing import TYPE_CHECKING

import torch
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.weight_update import SharedMemWeightSyncScheme

from afst_rl import keys
from afst_rl.cpu import resolve_threads
from afst_rl.training.factory import make_env, scenario_kwargs
from afst_rl.training.run import training_stream
from afst_rl.wait_policy import spawns_workers

if TYPE_CHECKING:
    from afst_rl.training.run import TrainConfig


def _env_factory(cfg: TrainConfig, worker: int):
    return functools.partial(
        make_env,
        scenario=cfg.scenario,
        num_envs=cfg.num_envs,
        seed=training_stream(cfg.seed, worker),  # checked by check_settings
        mode=cfg.mode,
        action=cfg.action,
        scenario_kwargs=training_scenario_kwargs(cfg),
    )


def training_scenario_kwargs(cfg: TrainConfig) -> dict:
    """The scenario arguments of the training envs: :func:`scenario_kwargs`, and for the drawn
    scenarios (all but from_map) ``episodes_per_layout`` when it is not the default 8."""
    kwargs = scenario_kwargs(cfg)
    if cfg.scenario != "from_map" and cfg.episodes_per_layout != 8:
        kwargs["episodes_per_layout"] = cfg.episodes_per_layout
    return kwargs


def make_collector(cfg: TrainConfig, actor, total_frames: int):
    """Collector (W = 1, in-process), MultiSyncCollector (DPPO workers) or Ray collector."""
    common = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        auto_register_policy_transforms=False,
    )
    if not spawns_workers(cfg.collector, cfg.workers):
        return Collector(_env_factory(cfg, 0)(), actor, **common)
    factories = [_env_factory(cfg, w) for w in range(cfg.workers)]
    if cfg.collector == "multisync":
        # Workers step their envs at the same time, so each gets cores // workers threads; the
        # learner runs while they wait and keeps its own count (torchrl would cut it to
        # threads - workers).
        return MultiSyncCollector(
            factories,
            actor,
            cat_results=0,
            num_threads=torch.get_num_threads(),
            num_sub_threads=resolve_threads(cfg.threads, cfg.workers),
            # Workers keep a private copy of the weights and take the learner's new ones only at
            # update_policy_weights_(), so no policy call reads a half-updated network (torchrl's
            # default becomes atomic in v0.16; it is set here so that the behaviour does not move).
            weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)},
            **common,
        )
    return RayCollection(cfg, factories, actor, **common)


def contiguous_copy(module: torch.nn.Module) -> torch.nn.Module:
    """A deep copy of ``module`` whose parameters and buffers are contiguous tensors."""
    clone = copy.deepcopy(module)
    for t in itertools.chain(clone.parameters(), clone.buffers()):
        t.data = t.data.contiguous()
    return clone


class RayCollection:
    """torchrl's RayCollector (``sync=True``: one batch per remote collector, stacked on dim 0)
    with the learner's policy mirrored in contiguous tensors.

    RayCollector sends weights with torch.distributed, which takes contiguous tensors only, and
    receives them into buffers shaped like the remote copy of the policy; the CNN keeps its
    weights channels-last. So the remote collectors get a contiguous copy of the policy, and
    :meth:`update_policy_weights_` copies the learner's current weights into that copy before
    torchrl sends them. Iteration, ``shutdown`` and every other attribute are the RayCollector's.

    Ray itself: a cluster already joined with ``ray.init(...)`` is used as it is; otherwise
    ``ray_address`` (None: start a local cluster; "auto": join the one ``ray start`` made on
    this machine; "host:port": join that head node) is passed to ``ray.init``.
    """

    def __init__(self, cfg: TrainConfig, factories: list, actor, **common) -> None:
        try:
            import ray
            from torchrl.collectors.distributed import RayCollector
            from torchrl.collectors.distributed.ray import DEFAULT_RAY_INIT_CONFIG
        except ImportError as err:  # pragma: no cover - optional extra
            raise ImportError("collector=ray needs the ray extra: pip install -e '.[ray]'") from err
        common.pop("auto_register_policy_transforms", None)
        self.actor = actor
        self.mirror = contiguous_copy(actor)
        init = {**DEFAULT_RAY_INIT_CONFIG, "address": cfg.ray_address, "ignore_reinit_error": True}
        self.collector = RayCollector(
            factories,
            self.mirror,
            num_collectors=cfg.workers,
            sync=True,
            ray_init_config=None if ray.is_initialized() else init,
            **common,
        )
        self.collector.update_policy_weights_()  # connect, so the first batch uses them too

    def __iter__(self):
        return iter(self.collector)

    def update_policy_weights_(self) -> None:
        with torch.no_grad():
            for mine, theirs in zip(self.mirror.parameters(), self.actor.parameters(), strict=True):
                mine.copy_(theirs)
            for mine, theirs in zip(self.mirror.buffers(), self.actor.buffers(), strict=True):
                mine.copy_(theirs)
        self.collector.update_policy_weights_()

    def __getattr__(self, name: str):
        return getattr(self.collector, name)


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
