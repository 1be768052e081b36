"""The training entry point: each ``algorithm`` gets its own config class and trainer, the Hydra
tree composes into the chosen one, and the shipped checkpoints' stored configs still parse."""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import pytest

from afst_rl import keys
from afst_rl.evaluation.policies import load_learned
from afst_rl.training.cli import CONF_DIR, config_from_hydra
from afst_rl.training.dqn import DQNConfig
from afst_rl.training.ppo import PPOConfig
from afst_rl.training.train import config_from_dict

CHECKPOINTS = Path(__file__).resolve().parents[1] / "checkpoints"
SHIPPED = sorted(CHECKPOINTS.rglob("*.pt"))  # checkpoints/reproduce/ too


def compose(*overrides: str):
    with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra.compose("train", overrides=list(overrides))


def test_each_algorithm_composes_into_its_own_config():
    ppo = config_from_hydra(compose())
    assert type(ppo) is PPOConfig and not hasattr(ppo, "replay_size")
    dqn = config_from_hydra(compose("method=sddqn"))
    assert type(dqn) is DQNConfig and (dqn.replay_size, dqn.batch_size) == (50_000, 256)
    assert not hasattr(dqn, "policy_iters") and "policy_lr" not in dqn.to_dict()
    assert dqn.action.kind == "discrete" and dqn.gamma == 0.975


def test_the_other_trainers_setting_on_the_command_line_is_an_error():
    with pytest.raises(ValueError, match=r"\['policy_iters'\] do not apply to algorithm='dqn'"):
        config_from_hydra(compose("method=sddqn", "policy_iters=5"), overrides=["policy_iters=5"])
    with pytest.raises(ValueError, match=r"\['q_lr'\] do not apply to algorithm='ppo'"):
        config_from_hydra(compose("+q_lr=0.1"), overrides=["+q_lr=0.1"])
    with pytest.raises(ValueError, match="unknown training setting"):
        config_from_hydra(compose("method=sddqn", "+learning_rate=0.1"))
    with pytest.raises(ValueError, match="algorithm must be one of"):
        config_from_hydra(compose("+algorithm=a2c"))


def test_configs_round_trip_and_reject_the_wrong_algorithm():
    for cfg in (
        PPOConfig(num_envs=8, frames_per_batch=64),
        DQNConfig(num_envs=8, frames_per_batch=64),
    ):
        again = config_from_dict(json.loads(json.dumps(cfg.to_dict())))
        assert again == cfg and type(again) is type(cfg)
    with pytest.raises(ValueError, match="PPOConfig is for algorithm='ppo'"):
        PPOConfig(algorithm="dqn")
    with pytest.raises(ValueError, match="batch_size must be a positive integer"):
        DQNConfig(batch_size=0)


@pytest.mark.skipif(not SHIPPED, reason="no shipped checkpoints")
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.relative_to(CHECKPOINTS).as_posix())
def test_shipped_checkpoints_parse_and_load(path):
    stored = json.loads(path.with_suffix(".config.json").read_text())
    cfg = config_from_dict(stored)
    assert type(cfg) is (DQNConfig if stored.get("algorithm") == "dqn" else PPOConfig)
    loaded = load_learned(path)
    assert loaded.name == path.stem
    assert keys.ACTION in loaded.policy(_obs()).keys()


def _obs():
    import torch
    from tensordict import TensorDict

    return TensorDict(
        {keys.LOCAL_MAP: torch.zeros(2, 1, 48, 48), keys.GOAL: torch.ones(2, 2)}, batch_size=[2]
    )


def test_a_python_default_run_is_the_command_line_default_run():
    """PPOConfig() and a bare `afst-train` are the same run, setting for setting; so are
    DQNConfig's own settings and `afst-train method=sddqn`'s (one source of truth for defaults)."""
    cli, python = config_from_hydra(compose()), PPOConfig()
    differ = {
        name: (getattr(cli, name), getattr(python, name))
        for name in PPOConfig.__dataclass_fields__
        if getattr(cli, name) != getattr(python, name)
    }
    assert differ == {}
    sddqn = config_from_hydra(compose("method=sddqn"), overrides=["method=sddqn"])
    own = {"replay_size", "batch_size", "updates_per_batch", "q_lr", "eps_init", "eps_end"}
    own |= {"eps_frames", "target_tau"}
    assert {n: getattr(sddqn, n) for n in own} == {n: getattr(DQNConfig(), n) for n in own}
