"""The training entry point: the config class and trainer of each ``algorithm``, and the
schema afst-train composes its config on.

cfg = config_from_dict({"method": "sddqn", "algorithm": "dqn", ...})  # -> DQNConfig
train(cfg)                                                            # -> train_dqn(cfg)
"""

from __future__ import annotations

import copy
import functools
from dataclasses import field, make_dataclass
from typing import Any

from afst_rl.bounds import Bound, declared_bounds
from afst_rl.training.dqn import DQNConfig, build_qnet, train_dqn
from afst_rl.training.ppo import PPOConfig, build_networks, train_ppo
from afst_rl.training.run import TrainConfig, prepare_resume
from afst_rl.training.run_lock import run_lock

CONFIGS: dict[str, type[TrainConfig]] = {"ppo": PPOConfig, "dqn": DQNConfig}
# conf/train.yaml's first default: every trainer's settings at their dataclass defaults
TRAIN_SCHEMA = "train_schema"
# Settings afst-train sets itself, not in the composed tree: the run's folder is Hydra's
# (hydra.run.dir, runs/${method}/${ablation}/seed${seed} in conf/train.yaml)
CLI_ONLY = ("run_dir",)


def train_defaults() -> dict:
    """Every setting of every trainer at its dataclass default, as one tree (the shape of a
    config.json): the shared and PPO settings of ``PPOConfig()`` (so ``algorithm`` is "ppo"),
    then SDDQN's own of ``DQNConfig()``. afst-train composes one tree for every method and the
    chosen trainer's config drops the other's settings (:func:`config_from_hydra`)."""
    tree = PPOConfig().to_dict()
    for name, value in DQNConfig().to_dict().items():
        tree.setdefault(name, value)
    return tree


def _schema(name: str, defaults: dict) -> type:
    """A dataclass of ``defaults``' keys (nested dicts as nested dataclasses), each typed Any.

    The keys are the schema (``num_envs=8`` overrides one, ``num_enns=8`` is refused by name);
    the values stay untyped for OmegaConf, so a bad one reaches the config's own bound and its
    one-line message (OmegaConf would turn ``progress=yes`` into True, and refuse
    ``num_envs=abc`` in a multi-line Hydra error)."""
    specs = []
    for key, value in defaults.items():
        if isinstance(value, dict):
            nested = _schema(f"{name}_{key}", value)
            specs.append((key, nested, field(default_factory=nested)))
        else:
            specs.append((key, Any, field(default_factory=functools.partial(copy.deepcopy, value))))
    return make_dataclass(name, specs)


def register_train_config() -> str:
    """Store the settings of every trainer (:func:`train_defaults`) as a structured config in
    Hydra's ConfigStore, under the name conf/train.yaml's defaults list starts from, and return
    that name. So ``TrainConfig()`` (its subclasses') and a bare ``afst-train`` are one run,
    and the YAML files hold only what differs from the dataclasses (:data:`CLI_ONLY` aside).
    Done when this module is imported; afst-train and
    :func:`afst_rl.training.cli.compose_train` call it too."""
    from hydra.core.config_store import ConfigStore

    tree = {k: v for k, v in train_defaults().items() if k not in CLI_ONLY}
    ConfigStore.instance().store(name=TRAIN_SCHEMA, node=_schema("TrainSchema", tree))
    return TRAIN_SCHEMA


def setting_bounds() -> dict[str, Bound]:
    """The declared bound of every setting of every trainer, by dotted name (shared ones once)."""
    return {name: b for cls in CONFIGS.values() for name, b in declared_bounds(cls).items()}


def config_class(algorithm: str) -> type[TrainConfig]:
    """The config dataclass of a trainer ("ppo" -> PPOConfig, "dqn" -> DQNConfig)."""
    if algorithm not in CONFIGS:
        raise ValueError(f"algorithm must be one of {tuple(CONFIGS)}, got {algorithm!r}")
    return CONFIGS[algorithm]


def config_from_dict(d: dict) -> TrainConfig:
    """The trainer config of a plain dict (a config.json, or a checkpoint's ``config``); entries
    that belong to the other trainer are ignored. ``algorithm`` defaults to "ppo"."""
    return config_class(d.get("algorithm", "ppo")).from_dict(d)


def build_policy(cfg: TrainConfig):
    """The network that acts: the PPO actor, or SDDQN's Q network (greedy over its values)."""
    if isinstance(cfg, DQNConfig):
        return build_qnet(cfg)
    return build_networks(cfg)[0]


def train(cfg: TrainConfig) -> dict:
    """Run the trainer of ``cfg``'s algorithm; returns the final counters and metrics.

    With ``cfg.resume``, the checkpoint is checked first: one that does not read, or that was
    trained with another method, architecture or action pipeline, is a CheckpointError before
    anything is written; the scalar logs are rewound to its step. The run folder is held
    (its run.lock, :func:`~afst_rl.training.run_lock.run_lock`) from then until training ends: a
    folder that another process trains is a RunBusyError.
    """
    if not isinstance(cfg, (DQNConfig, PPOConfig)):
        raise TypeError(f"train() needs a PPOConfig or DQNConfig, got {type(cfg).__name__}")
    with run_lock(cfg.run_dir):
        if cfg.resume:
            prepare_resume(cfg)
        if isinstance(cfg, DQNConfig):
            return train_dqn(cfg)
        return train_ppo(cfg)


register_train_config()
