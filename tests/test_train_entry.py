"""The training entry point: each ``algorithm`` gets its own config class and trainer, the Hydra
tree composes into the chosen one, and the shipped checkpoints' stored configs still parse."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from afst_rl import keys
from afst_rl.evaluation.policies import load_learned
from afst_rl.training.cli import CONF_DIR, compose_train, config_from_hydra, explicit_settings
from afst_rl.training.dqn import DQNConfig
from afst_rl.training.ppo import PPOConfig
from afst_rl.training.run import flat_settings
from afst_rl.training.train import CLI_ONLY, config_from_dict, train_defaults

CHECKPOINTS = Path(__file__).resolve().parents[1] / "checkpoints"
SHIPPED = sorted(CHECKPOINTS.rglob("*.pt"))  # checkpoints/reproduce/ too


def compose(*overrides: str):
    return compose_train(overrides)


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
    # every trainer's keys are in the tree (the ConfigStore schema): no "+" to set one
    with pytest.raises(ValueError, match=r"\['q_lr'\] do not apply to algorithm='ppo'"):
        config_from_hydra(compose("q_lr=0.1"), overrides=["q_lr=0.1"])
    with pytest.raises(ValueError, match=r"unknown training setting\(s\) \['learning_rate'\]"):
        config_from_hydra(compose("method=sddqn", "+learning_rate=0.1"))
    with pytest.raises(ValueError, match=r"unknown training setting\(s\) \['lr'\]"):
        config_from_hydra(compose("+action.lr=0.1", "+lr=1"))
    with pytest.raises(ValueError, match="algorithm must be one of"):
        config_from_hydra(compose("algorithm=a2c"))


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
    ablation = stored.get("ablation", "none")
    method = stored["method"] if ablation == "none" else f"{stored['method']}-{ablation}"
    assert loaded.name == method  # afst-general.pt is an afst policy
    assert keys.ACTION in loaded.policy(_obs()).keys()


def _obs():
    import torch
    from tensordict import TensorDict

    return TensorDict(
        {keys.LOCAL_MAP: torch.zeros(2, 1, 48, 48), keys.GOAL: torch.ones(2, 2)}, batch_size=[2]
    )


def test_a_python_default_run_is_the_command_line_default_run():
    """PPOConfig() and a bare `afst-train` are the same run, field by field (nested ones too,
    with their types: 4800.0, not the 4800 a YAML once gave); DQNConfig() and `afst-train
    method=sddqn` share every setting that conf/method/sddqn.yaml does not set."""
    cli, python = config_from_hydra(compose()), PPOConfig()
    for name in sorted(set(PPOConfig.__dataclass_fields__) - set(CLI_ONLY)):
        got, want = getattr(cli, name), getattr(python, name)
        assert (got, type(got)) == (want, type(want)), name
    assert flat_settings(cli.to_dict()) == flat_settings(python.to_dict())
    sddqn = config_from_hydra(compose("method=sddqn"), overrides=["method=sddqn"])
    recipe = {"method", "algorithm", "action", "frames_per_batch"}  # what sddqn.yaml decides
    for name in sorted(set(DQNConfig.__dataclass_fields__) - set(CLI_ONLY) - recipe):
        assert getattr(sddqn, name) == getattr(DQNConfig(), name), name
    assert (sddqn.method, sddqn.action.kind, sddqn.frames_per_batch) == ("sddqn", "discrete", 1024)


def test_the_composed_tree_is_the_dataclasses_and_the_yaml_only_overrides():
    """The tree afst-train composes has exactly the trainers' settings at their defaults
    (conf/train.yaml sets no value of its own, and the cpu preset sets none: it is the
    defaults); a group option sets only keys of the schema."""
    tree = OmegaConf.to_container(compose(), resolve=True)
    assert tree == {k: v for k, v in train_defaults().items() if k not in CLI_ONLY}
    own = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "train.yaml"))
    assert set(own) == {"defaults", "hydra"}
    assert not OmegaConf.to_container(OmegaConf.load(CONF_DIR / "preset" / "cpu.yaml"))
    known = set(flat_settings(train_defaults()))
    for path in sorted(CONF_DIR.glob("*/*.yaml")):
        content = OmegaConf.to_container(OmegaConf.load(path)) or {}
        content = {k: v for k, v in content.items() if k not in ("defaults", "hydra")}
        prefix = "" if "@package _global_" in path.read_text() else f"{path.parent.name}."
        assert {prefix + k for k in flat_settings(content)} <= known, path


def test_a_typo_in_a_key_is_refused_by_name():
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException, match="num_enns"):
        compose("num_enns=8")
    with pytest.raises(ConfigCompositionException, match="action.tau_pt"):
        compose("action.tau_pt=0.2")
    with pytest.raises(ConfigCompositionException, match="run_dir"):  # hydra.run.dir= is
        compose("run_dir=elsewhere")


def test_preset_cpu_on_resume_sets_the_paper_presets_keys_to_the_defaults():
    """conf/preset/cpu.yaml is empty; ``resume=... preset=cpu`` still sets what it set when it
    repeated the defaults: the keys preset=paper sets, at the defaults."""
    cfg = compose("preset=cpu")
    changes = explicit_settings(cfg, ["preset=cpu"], {"preset": "cpu"})
    paper = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "preset" / "paper.yaml"))
    assert set(changes) == set(paper)
    assert changes == {k: getattr(PPOConfig(), k) for k in paper}
    paper_changes = explicit_settings(
        compose("preset=paper"), ["preset=paper"], {"preset": "paper"}
    )
    assert paper_changes == paper


@pytest.mark.parametrize(
    "args, shows",
    [
        (["network=authors", "--cfg", "job"], "channels:\n  - 64\n  - 128\n  - 256"),
        (["--cfg", "job", "network=authors"], "channels:\n  - 64\n  - 128\n  - 256"),
        (["network=authors", "--info"], "Installed Hydra Plugins"),
        (["--info"], "Installed Hydra Plugins"),
        (["network=authors", "--help"], "== Configuration groups =="),
        (["--cfg", "job"], "method: afst"),
    ],
)
def test_hydra_flags_work_after_overrides_as_in_any_hydra_app(tmp_path, args, shows):
    """afst-train adds overrides of its own (hydra.output_subdir=null); placed after a flag
    they were read as its value (--info: invalid choice) or refused (--cfg job: unrecognized
    arguments)."""
    import subprocess
    import sys

    entry = "import sys; from afst_rl.cli import train; sys.argv[0] = 'afst-train'; train()"
    done = subprocess.run(
        [sys.executable, "-c", entry, *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-1500:]
    assert shows in done.stdout
    assert not list(tmp_path.iterdir())  # shows, runs nothing, writes nothing
