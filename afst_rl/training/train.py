"""The training entry point: the config class and trainer of each ``algorithm``.

cfg = config_from_dict({"method": "sddqn", "algorithm": "dqn", ...})  # -> DQNConfig
train(cfg)                                                            # -> train_dqn(cfg)
"""

from __future__ import annotations

from afst_rl.training.dqn import DQNConfig, build_qnet, train_dqn
from afst_rl.training.ppo import PPOConfig, build_networks, train_ppo
from afst_rl.training.run import TrainConfig, prepare_resume

CONFIGS: dict[str, type[TrainConfig]] = {"ppo": PPOConfig, "dqn": DQNConfig}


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
    anything is written; the scalar logs are rewound to its step.
    """
    if cfg.resume:
        prepare_resume(cfg)
    if isinstance(cfg, DQNConfig):
        return train_dqn(cfg)
    if isinstance(cfg, PPOConfig):
        return train_ppo(cfg)
    raise TypeError(f"train() needs a PPOConfig or DQNConfig, got {type(cfg).__name__}")
