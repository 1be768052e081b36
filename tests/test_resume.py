"""Resume (issue 9): a resumed run keeps its own settings and folder, applies and prints only the
command-line overrides, refuses another architecture, method or action pipeline; checkpoints
that are not checkpoints; stray temporary files; scalar logs without a repeated step; every
numeric setting validated up front, naming the key."""

from __future__ import annotations

import json
import math

import pytest
from tiny_runs import TINY_ARGS, config_with, tiny_config
from torchrl.record.loggers import CSVLogger, TensorboardLogger

from afst_rl.checkpoint import CheckpointError, load_checkpoint
from afst_rl.training.dqn import DQNConfig
from afst_rl.training.factory import ActionConfig
from afst_rl.training.ppo import PPOConfig
from afst_rl.training.train import setting_bounds, train


def _config(run) -> dict:
    return json.loads((run / "config.json").read_text())


# ------------------------------------------------------------------------------ resume settings
def test_resume_keeps_the_runs_settings_and_folder_and_prints_the_overrides(tmp_path, cli):
    run = tmp_path / "myrun"
    rc, _, err = cli(*TINY_ARGS, "total_frames=128", "seed=3", f"hydra.run.dir={run}")
    assert rc == 0, err
    first = _config(run)
    assert (first["num_envs"], first["frames_per_batch"], first["total_frames"]) == (8, 64, 128)

    rc, out, err = cli(f"resume={run / 'last.pt'}", "total_frames=256", "eval_every=500")
    assert rc == 0, err
    again = _config(run)
    # the run's own settings, in the run's own folder; only the two overrides differ
    changed = {k for k in first if first[k] != again[k]}
    assert changed == {"total_frames", "eval_every", "resume"}, changed
    assert (again["num_envs"], again["frames_per_batch"], again["seed"]) == (8, 64, 3)
    assert again["network"] == first["network"] and again["run_dir"] == first["run_dir"]
    assert load_checkpoint(run / "last.pt")["counters"]["frames"] == 256
    assert not (tmp_path / "runs").exists()  # nothing written to the default run folder
    assert "resuming" in out and "epoch 2, 128 decisions" in out
    assert "total_frames: 128 -> 256" in out and "eval_every: 1000 -> 500" in out
    assert "num_envs" not in out


def _weights(path) -> dict:
    ckpt = load_checkpoint(path)
    return {k: v for part in ("policy", "value") if part in ckpt for k, v in ckpt[part].items()}


@pytest.mark.parametrize(
    "overrides, moved",
    [((), True), (("policy_lr=1e-12", "value_lr=1e-12"), False)],
    ids=["own-lr", "tiny-lr"],
)
def test_resumed_learning_rates_take_effect(tmp_path, cli, overrides, moved):
    """The optimiser state restored from last.pt carries the saved rate; a resume's policy_lr
    and value_lr must replace it: at 1e-12 the weights stay put, at the run's own they move."""
    run = tmp_path / "r"
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", f"hydra.run.dir={run}")
    assert rc == 0, err
    before = _weights(run / "last.pt")
    rc, _, err = cli(f"resume={run / 'last.pt'}", "total_frames=128", *overrides)
    assert rc == 0, err
    after = _weights(run / "last.pt")
    change = max(float((after[k] - before[k]).abs().max()) for k in before)
    assert (change > 1e-5) if moved else (change < 1e-9), change


def test_resumed_q_lr_takes_effect(tmp_path):
    from tiny_runs import tiny_dqn_config

    run = tmp_path / "q"
    train(tiny_dqn_config(run))
    before = load_checkpoint(run / "last.pt")["policy"]
    resumed = tiny_dqn_config(run, total_frames=384, q_lr=1e-12, resume=str(run / "last.pt"))
    train(resumed)
    after = load_checkpoint(run / "last.pt")
    assert after["counters"]["frames"] == 384
    assert max(float((after["policy"][k] - v).abs().max()) for k, v in before.items()) < 1e-9
    assert {g["lr"] for g in after["q_opt"]["param_groups"]} == {1e-12}


def _other_value(name: str, value):
    """A valid value of setting ``name`` other than ``value`` (for the resume test below)."""
    choices = {
        "collector": "multisync",
        "logger": "tensorboard",
        "precision": "bf16",
        "scenario": "dense",
        "ray_address": "auto",
        "max_wall_time": 99.0,
        "minibatch_size": 16,
        "frames_per_batch": 128,
        "num_envs": 16,
        "advantage_norm": "buffer",
        "target_kl": 0.01,
        "critic_loss": "l2",
        "value_target": "mc",
        "log_std_floor": -1.5,
    }
    if name in choices:
        return choices[name]
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value / 2 if value else 0.5
    raise AssertionError(f"no alternative value for {name}={value!r}")


@pytest.mark.parametrize("algorithm", ["ppo", "dqn"])
def test_every_setting_a_resume_accepts_reaches_the_resumed_config(tmp_path, algorithm):
    """Each top-level setting not fixed on resume, changed on resume, is the resumed run's."""
    from afst_rl.training.cli import resumed_config
    from afst_rl.training.run import FIXED_ON_RESUME

    cls = PPOConfig if algorithm == "ppo" else DQNConfig
    run = tmp_path / "r"
    base = tiny_config(run, total_frames=64).to_dict()
    if algorithm == "dqn":
        base = {**base, "method": "sddqn", "algorithm": "dqn", "action": {"kind": "discrete"}}
        base.update(total_frames=4096, batch_size=16)  # a budget that reaches an update
    saved = cls.from_dict(base)
    from afst_rl.checkpoint import save_checkpoint
    from afst_rl.training.run import new_counters, run_record

    run.mkdir()
    (run / "config.json").write_text(json.dumps(saved.to_dict()))
    save_checkpoint(
        run / "last.pt", {**run_record(saved), "policy": {}, "counters": new_counters()}
    )
    # map / tasks / init_from name files (tests/test_train_on_map.py covers them)
    skip = set(FIXED_ON_RESUME) | {"run_dir", "resume", "action", "network", "workers"}
    skip |= {"map", "tasks", "init_from"}
    names = [n for n in cls.__dataclass_fields__ if n not in skip]
    assert len(names) >= 25
    for name in names:
        new = _other_value(name, getattr(saved, name))
        changes = {name: new}
        if name == "collector":
            changes["workers"] = 2
        cfg = resumed_config(str(run / "last.pt"), changes, str(run)).config
        assert getattr(cfg, name) == new, name


def test_resume_with_no_override_says_so(tmp_path, cli):
    run = tmp_path / "r"
    train(tiny_config(run, total_frames=64))
    (run / "config.json").write_text(json.dumps(tiny_config(run, total_frames=64).to_dict()))
    rc, out, err = cli(f"resume={run / 'last.pt'}")
    assert rc == 0, err
    assert "with the run's own settings (no overrides)" in out


@pytest.mark.parametrize(
    "override, what",
    [
        ("network.hidden=32", "network.hidden: 16 in the checkpoint, 32 here (the architecture"),
        ("method=camdrl", "method: 'afst' in the checkpoint, 'camdrl' here (the method"),
        ("ablation=egae", "(the method differs)"),
        (
            "action.tau_tp=0.8",
            "action.tau_tp: 0.4 in the checkpoint, 0.8 here (the action pipeline",
        ),
        ("mode=mode2", "(the action pipeline differs)"),
    ],
)
def test_resume_refuses_an_other_architecture_method_or_action_pipeline(
    tmp_path, cli, override, what
):
    run = tmp_path / "r"
    train(tiny_config(run, total_frames=64))
    before = (run / "last.pt").read_bytes()
    rc, _, err = cli(f"resume={run / 'last.pt'}", override, "total_frames=128")
    assert rc == 2
    assert "a resumed run keeps its architecture, method and action pipeline" in err
    assert what in err
    assert (run / "last.pt").read_bytes() == before


def test_resume_override_that_repeats_the_runs_value_is_accepted(tmp_path, cli):
    run = tmp_path / "r"
    train(tiny_config(run, total_frames=64))
    rc, out, err = cli(f"resume={run / 'last.pt'}", "network.hidden=16", "total_frames=128")
    assert rc == 0, err
    assert "network.hidden: 16 -> 16 (unchanged)" in out


def test_resume_of_a_checkpoint_outside_a_run_folder_needs_a_folder(tmp_path, cli):
    run = tmp_path / "r"
    train(tiny_config(run, total_frames=64))
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / "afst.pt").write_bytes((run / "last.pt").read_bytes())
    rc, _, err = cli(f"resume={shipped / 'afst.pt'}", "total_frames=128")
    assert rc == 2 and "is not in a run folder" in err and "hydra.run.dir=" in err
    fork = tmp_path / "fork"
    rc, out, err = cli(f"resume={shipped / 'afst.pt'}", "total_frames=128", f"hydra.run.dir={fork}")
    assert rc == 0, err
    assert load_checkpoint(fork / "last.pt")["counters"]["frames"] == 128
    assert not (shipped / "last.pt").exists()


def test_resume_of_a_missing_checkpoint_says_not_found(tmp_path, cli):
    rc, _, err = cli(f"resume={tmp_path / 'nowhere' / 'last.pt'}")
    assert rc == 2 and "checkpoint not found" in err and str(tmp_path / "nowhere") in err
    assert "run folder" not in err


def test_train_refuses_another_methods_checkpoint(tmp_path):
    run = tmp_path / "afst"
    train(tiny_config(run, total_frames=64))
    cfg = tiny_config(tmp_path / "camdrl", method="camdrl", resume=str(run / "last.pt"))
    with pytest.raises(CheckpointError, match="method: 'afst' in the checkpoint, 'camdrl' here"):
        train(cfg)
    assert not (tmp_path / "camdrl" / "last.pt").exists()
    camdrl = tiny_config(
        tmp_path / "c2",
        method="camdrl",
        action=ActionConfig(kind="fixed"),
        estimator="gae",
        resume=str(run / "last.pt"),
    )
    with pytest.raises(CheckpointError, match="action.kind: 'tp' in the checkpoint, 'fixed' here"):
        train(camdrl)


def test_fresh_run_does_not_overwrite_a_finished_one(tmp_path):
    run = tmp_path / "r"
    train(tiny_config(run, total_frames=64))
    before = (run / "last.pt").read_bytes()
    with pytest.raises(CheckpointError, match="already holds a run.*resume="):
        train(tiny_config(run, total_frames=64))
    assert (run / "last.pt").read_bytes() == before


@pytest.mark.parametrize("keep", ["best.pt", "config.json"])
def test_fresh_run_refuses_a_folder_with_any_checkpoint_or_config(tmp_path, cli, keep):
    """A folder with a best.pt but no last.pt (or only a config.json) is a run too: a fresh
    start there is refused, before anything (config.json, logs, .hydra/) is rewritten."""
    run = tmp_path / "r"
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", "seed=1", f"hydra.run.dir={run}")
    assert rc == 0, err
    (run / "best.pt").write_bytes((run / "last.pt").read_bytes())
    (run / "last.pt").unlink()
    if keep == "config.json":
        (run / "best.pt").unlink()
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    assert run / ".hydra" / "overrides.yaml" in before
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", "seed=2", f"hydra.run.dir={run}")
    assert rc == 2 and f"already holds a run ({keep}" in err, err
    after = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    assert after == before  # .hydra/ included: the refused run wrote nothing


def test_resume_auto_restarts_a_start_without_checkpoint_but_not_one_with_best_pt(tmp_path, cli):
    run = tmp_path / "job"
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", f"hydra.run.dir={run}")
    assert rc == 0, err
    (run / "last.pt").unlink()  # as if it died before its first checkpoint
    rc, out, err = cli(*TINY_ARGS, "total_frames=64", "resume=auto", f"hydra.run.dir={run}")
    assert rc == 0, err
    assert "holds no checkpoint, only the config.json" in out and (run / "last.pt").is_file()
    (run / "best.pt").write_bytes((run / "last.pt").read_bytes())
    (run / "last.pt").unlink()
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", "resume=auto", f"hydra.run.dir={run}")
    assert rc == 2 and "already holds a run (best.pt, config.json)" in err


def test_hydra_files_are_written_for_a_run_that_starts(tmp_path, cli):
    import yaml

    run = tmp_path / "r"
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", "seed=4", f"hydra.run.dir={run}")
    assert rc == 0, err
    assert "seed=4" in yaml.safe_load((run / ".hydra" / "overrides.yaml").read_text())
    assert yaml.safe_load((run / ".hydra" / "config.yaml").read_text())["seed"] == 4
    hydra_node = yaml.safe_load((run / ".hydra" / "hydra.yaml").read_text())["hydra"]
    assert hydra_node["output_subdir"] == ".hydra"
    rc, _, err = cli(
        *TINY_ARGS, "total_frames=64", "hydra.output_subdir=null", f"hydra.run.dir={tmp_path / 'n'}"
    )
    assert rc == 0, err
    assert (tmp_path / "n" / "last.pt").is_file() and not (tmp_path / "n" / ".hydra").exists()


# ------------------------------------------------------------------------------ checkpoint files
@pytest.mark.parametrize(
    "content", [b"step,value\n1,2\n", bytes(range(256)) * 8, b""], ids=["text", "random", "empty"]
)
def test_a_file_named_pt_that_is_no_checkpoint(tmp_path, cli, content):
    path = tmp_path / "last.pt"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match="last.pt' is not a checkpoint"):
        load_checkpoint(path)
    rc, _, err = cli(f"resume={path}", "hydra.run.dir=elsewhere")
    assert rc == 2 and "is not a checkpoint" in err and "Traceback" not in err


def test_corrupted_last_checkpoint_is_a_clear_error_naming_the_good_ones(tmp_path, cli):
    run = tmp_path / "r"
    train(tiny_config(run, total_frames=128, eval_every=1))
    assert (run / "best.pt").is_file()
    data = (run / "last.pt").read_bytes()
    (run / "last.pt").write_bytes(data[: len(data) // 2])  # cut short
    rc, _, err = cli(f"resume={run / 'last.pt'}", "total_frames=256")
    assert rc == 2
    assert "cannot resume" in err and "last.pt' is not a checkpoint" in err
    assert f"{run / 'best.pt'} (epoch" in err and "resume=<path>" in err
    with pytest.raises(CheckpointError, match="checkpoints of this run that do read"):
        train(tiny_config(run, total_frames=256, eval_every=1, resume=str(run / "last.pt")))


def test_stray_temporary_files_are_removed_on_start(tmp_path, capsys):
    run = tmp_path / "r"
    train(tiny_config(run, total_frames=64))
    stray = run / "last.pt.k3j4h5.tmp"
    stray.write_bytes(b"\x80half a checkpoint")
    other = run / "notes.tmp"
    other.write_text("mine")
    train(tiny_config(run, total_frames=128, resume=str(run / "last.pt")))
    assert not stray.exists() and other.exists()
    assert f"removed {stray}" in capsys.readouterr().out


# ------------------------------------------------------------------------------ scalar logs
def _die_after_logging(monkeypatch, logger_cls, at: int) -> None:
    """Kill (KeyboardInterrupt) the run as soon as it has logged some of the scalars of step ``at``."""
    real = logger_cls.log_scalar

    def log_scalar(self, name, value, step=None):
        real(self, name, value, step=step)
        if step == at and name == "frames":
            raise KeyboardInterrupt

    monkeypatch.setattr(logger_cls, "log_scalar", log_scalar)


def _csv_steps(run, name: str) -> list[int]:
    lines = (run / "logs" / "train" / "scalars" / f"{name}.csv").read_text().splitlines()
    return [int(line.split(",")[0]) for line in lines]


def test_csv_logs_do_not_repeat_a_step_after_resume(tmp_path, monkeypatch):
    run = tmp_path / "r"
    with monkeypatch.context() as m:
        _die_after_logging(m, CSVLogger, 192)
        with pytest.raises(KeyboardInterrupt):
            train(tiny_config(run, total_frames=256, checkpoint_every=2))
    assert load_checkpoint(run / "last.pt")["counters"]["frames"] == 128
    assert _csv_steps(run, "frames") == [64, 128, 192]  # epoch 3 was logged, not saved
    with (run / "logs" / "train" / "scalars" / "frames.csv").open("a") as f:
        f.write("19")  # and a line cut short by the kill
    train(tiny_config(run, total_frames=256, checkpoint_every=2, resume=str(run / "last.pt")))
    assert _csv_steps(run, "frames") == [64, 128, 192, 256]
    assert _csv_steps(run, "policy_loss") == [64, 128, 192, 256]


def test_tensorboard_logger_for_real_and_no_repeated_step_after_resume(tmp_path, monkeypatch):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = tmp_path / "r"
    cfg = dict(total_frames=256, checkpoint_every=2, logger="tensorboard")
    with monkeypatch.context() as m:
        _die_after_logging(m, TensorboardLogger, 192)
        with pytest.raises(KeyboardInterrupt):
            train(tiny_config(run, **cfg))
    first = {p.name for p in (run / "logs" / "train").glob("events.out.tfevents.*")}
    assert first
    train(tiny_config(run, **cfg, resume=str(run / "last.pt")))
    events = EventAccumulator(str(run / "logs" / "train"))
    events.Reload()
    frames = events.Scalars("frames")
    assert [e.step for e in frames] == [64, 128, 192, 256]
    assert [e.value for e in frames] == [64.0, 128.0, 192.0, 256.0]
    # the 192 that counts is the resumed run's (logged after the purge marker)
    wall = {e.step: e.wall_time for e in events.Scalars("wall_time")}
    assert wall[192] >= max(e.wall_time for e in frames if e.step <= 128)
    assert "policy_loss" in events.Tags()["scalars"]


# ------------------------------------------------------------------------------ validation
BAD_VALUES = {
    "seed": -1,
    "num_envs": 0,
    "workers": 0,
    "gamma": 0.0,
    "reward_scale": 0.0,
    "frames_per_batch": -64,
    "total_frames": 0,
    "max_wall_time": -1.0,
    "max_grad_norm": 0.0,
    "eval_every": 0,
    "eval_episodes": 0,
    "eval_seed": -5,
    "patience": -1,
    "checkpoint_every": 0,
    "snapshot_every": -1,
    "threads": -1,
    "progress": "yes",
    "action.tau_tp": 0.0,
    "action.fixed_duration": -0.4,
    "action.min_duration": -0.1,
    "action.max_duration": 0.0,
    "action.subgoal_steps": 0,
    "action.subgoal_radius": -2.5,
    "action.duration_cap": -1.0,
    "network.channels": [],
    "network.hidden": 0,
    "network.goal_hidden": -8,
    "network.map_size": 0,
    "network.trail": "yes",
    "map_resolution": 0,
    "episodes_per_layout": 0,
    "network.kernels": [3, 0],
    "network.stride": 0,
    "network.pool": 0,
    "network.map_hidden": -1,
    "network.hidden_layers": 0,
    "network.goal_frames": 4,
    "init_loc": [math.nan, 0.0],
    "init_log_std": math.inf,
    "lmbda": 1.5,
    "policy_lr": -3e-4,
    "value_lr": 0.0,
    "policy_iters": 0,
    "value_iters": 2.5,
    "minibatch_size": -1,
    "clip_epsilon": 0.0,
    "entropy_coeff": -0.01,
    "advantage_norm": "yes",
    "target_kl": -0.01,
    "critic_loss": "l1",
    "value_target": "td",
    "log_std_floor": math.inf,
    "bootstrap_timeouts": "no",
    "potential_shaping": "yes",
    "replay_size": 0,
    "batch_size": 0,
    "updates_per_batch": -1,
    "q_lr": 0.0,
    "eps_init": 1.5,
    "eps_end": -0.1,
    "eps_frames": 0,
    "target_tau": 0.0,
    # one of a set of choices
    "scenario": "nowhere",
    "mode": "mode3",
    "collector": "mpi",
    "logger": "wandb",
    "precision": "fp16",
    "estimator": "vtrace",
}


def _numeric_fields(cls, prefix: str = "") -> set[str]:
    return {
        prefix + f.name
        for f in cls.__dataclass_fields__.values()
        if any(t in str(f.type) for t in ("int", "float", "bool"))
    }


def test_every_numeric_setting_declares_a_bound_and_has_a_bad_value_here():
    from afst_rl.modules import NetworkSpec

    numeric = (
        _numeric_fields(PPOConfig)
        | _numeric_fields(DQNConfig)
        | _numeric_fields(ActionConfig, "action.")
        | _numeric_fields(NetworkSpec, "network.")
    )
    assert numeric - set(setting_bounds()) == set()
    assert set(BAD_VALUES) == set(setting_bounds())


@pytest.mark.parametrize("name", sorted(BAD_VALUES))
def test_bad_numeric_setting_is_refused_naming_the_key(name):
    value = BAD_VALUES[name]
    with pytest.raises(ValueError) as err:
        config_with(name, value)
    assert str(err.value).startswith(f"{name} must be "), err.value
    assert f"got {value!r}" in str(err.value) or name in ("network.channels", "network.kernels")


def test_bad_value_on_the_command_line_is_refused_before_anything_is_written(tmp_path, cli):
    run = tmp_path / "r"
    rc, _, err = cli(*TINY_ARGS, "policy_lr=-0.001", f"hydra.run.dir={run}")
    assert rc == 2
    assert "policy_lr must be a number > 0, got -0.001" in err
    assert not (run / "config.json").exists()
    rc, _, err = cli(*TINY_ARGS, "clip_epsilon=0", f"hydra.run.dir={run}")
    assert rc == 2 and "clip_epsilon must be a number in (0, 1), got 0" in err


def test_zero_where_zero_means_something_is_accepted():
    cfg = PPOConfig(num_envs=8, frames_per_batch=64, minibatch_size=0, entropy_coeff=0.0, threads=0)
    assert cfg.minibatch_size == 0


# ------------------------------------------------------------------------------ Hydra's parser
def test_plus_plus_resume_continues_in_the_runs_own_folder(tmp_path, cli):
    """``++resume=`` is the same override as ``resume=`` to Hydra, and so to afst-train: it
    continues the run in its own folder (it used to start a new folder)."""
    from afst_rl.training.cli import _resume_arguments

    run = tmp_path / "r"
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", f"hydra.run.dir={run}")
    assert rc == 0, err
    args = _resume_arguments([f"++resume={run / 'last.pt'}"])
    assert f"hydra.run.dir='{run}'" in args
    rc, out, err = cli(f"++resume={run / 'last.pt'}", "total_frames=128")
    assert rc == 0, err
    assert load_checkpoint(run / "last.pt")["counters"]["frames"] == 128
    assert not (tmp_path / "runs").exists()  # no new folder under the default run dir


# ------------------------------------------------------------------------------ files on disk
def test_training_curves_skip_a_line_cut_short_by_a_kill(tmp_path):
    from afst_rl.evaluation.curves import read_scalar

    scalars = tmp_path / "logs" / "train" / "scalars"
    scalars.mkdir(parents=True)
    (scalars / "val_success_rate.csv").write_text("4096,0.25\n8192,0.5\n12288,0.7")  # no newline
    assert read_scalar(tmp_path, "val_success_rate").tolist() == [[4096, 0.25], [8192, 0.5]]
    assert read_scalar(tmp_path, "nothing").shape == (0, 2)


def test_config_json_is_written_atomically(tmp_path, monkeypatch):
    """A write of config.json that fails half way (here: at the flush to disk) leaves the old
    file whole and no temporary file."""
    import os

    from afst_rl import checkpoint

    path = tmp_path / "config.json"
    path.write_text('{"seed": 1}')

    def broken_fsync(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", broken_fsync)
    with pytest.raises(OSError, match="No space left"):
        checkpoint.write_text_atomic(path, '{"seed": 2, "half": ')
    monkeypatch.undo()
    assert path.read_text() == '{"seed": 1}' and sorted(p.name for p in tmp_path.iterdir()) == [
        "config.json"
    ]
    checkpoint.write_text_atomic(path, '{"seed": 2}')
    assert json.loads(path.read_text()) == {"seed": 2}
