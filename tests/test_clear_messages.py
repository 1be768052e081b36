"""Issue 36's unclear-message probes: negative seeds of the argparse commands name the option,
Gazebo's 360 deg scan (last reading = first) is read, a training checkpoint given to
Planner.from_exported says what to do, Ctrl-C in afst-train is one line that says how to
continue, and a refused afst-train run leaves no empty cli.log of its own."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from tiny_runs import TINY_ARGS

from afst_rl import cli
from afst_rl.checkpoint import CheckpointError, load_checkpoint
from afst_rl.deploy import LaserScan, Planner
from afst_rl.training import loop

AFST = Path(__file__).parents[1] / "checkpoints" / "afst.pt"


# ------------------------------------------------------------------------------ --seed
@pytest.mark.parametrize("entry", [cli.render, cli.demo, cli.scenarios])
@pytest.mark.parametrize("seed", ["-1", "two"])
def test_a_bad_seed_names_the_option(entry, seed, capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        entry(["--seed", seed])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "Traceback" not in err
    assert f"argument --seed: must be an integer >= 0, got '{seed}'" in err, err
    assert list(tmp_path.iterdir()) == []  # refused before anything ran


# ------------------------------------------------------------------------------ 360 deg scans
def test_gazebo_full_turn_scan_drops_its_duplicate_last_reading():
    """Gazebo's 360 deg scan: N + 1 readings 2 pi / N apart from angle_min to angle_max =
    angle_min + 2 pi, the last one the first's direction again."""
    planner = Planner(lambda local_map, goal: None)
    n, inc = 360, 2 * math.pi / 360
    ranges = np.random.default_rng(0).uniform(0.2, 5.0, n)
    plain = LaserScan(ranges, 0.0, inc, 8.0, angle_max=(n - 1) * inc)
    gazebo = LaserScan(np.r_[ranges, ranges[0]], 0.0, inc, 8.0, angle_max=2 * math.pi)
    np.testing.assert_array_equal(planner.resample(gazebo), planner.resample(plain))
    # one reading further round overlaps the first two: still refused
    with pytest.raises(ValueError, match="full turn or more"):
        planner.resample(LaserScan(np.r_[ranges, ranges[:2]], 0.0, inc, 8.0))


# ------------------------------------------------------------------------------ from_exported
def test_from_exported_given_a_training_checkpoint_says_what_to_do(tmp_path):
    with pytest.raises(CheckpointError) as err:
        Planner.from_exported(AFST)
    message = str(err.value)
    assert f"'{AFST}' is a training checkpoint" in message
    assert f"Planner.from_checkpoint('{AFST}')" in message
    assert f"afst-export checkpoint={AFST} format=onnx" in message
    other = tmp_path / "other.pt"
    other.write_bytes(b"not a torch file")
    with pytest.raises(RuntimeError) as err:  # anything else: TorchScript's own error
        Planner.from_exported(other)
    assert not isinstance(err.value, CheckpointError)


# ------------------------------------------------------------------------------ Ctrl-C
def _ctrl_c_in(monkeypatch, epoch: int) -> None:
    """Ctrl-C in ``epoch``'s bookkeeping, before its validation, logs and last.pt."""
    real = loop.end_epoch

    def end_epoch(cfg, policy, counters, *rest):
        if counters["epoch"] == epoch:
            raise KeyboardInterrupt
        return real(cfg, policy, counters, *rest)

    monkeypatch.setattr(loop, "end_epoch", end_epoch)


def _interrupted(cli, *args: str) -> tuple[int, str, str]:
    """afst-train on ``args``; a KeyboardInterrupt that escapes it fails the test (only)."""
    try:
        return cli(*args)
    except KeyboardInterrupt:
        pytest.fail("Ctrl-C escaped afst-train as a KeyboardInterrupt")


def _interrupt_line(err: str) -> str:
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_ctrl_c_is_one_line_whose_resume_command_continues_the_run(tmp_path, cli, monkeypatch):
    run = tmp_path / "r"
    with monkeypatch.context() as m:
        _ctrl_c_in(m, 2)  # epoch 1's last.pt is saved (checkpoint_every=1)
        rc, out, err = _interrupted(cli, *TINY_ARGS, "total_frames=256", f"hydra.run.dir={run}")
    last = run / "last.pt"
    line = _interrupt_line(err)
    assert rc == 130 and "Traceback" not in out
    assert line == (
        f"afst-train: interrupted at epoch 2; {last} holds epoch 1; "
        f"continue with afst-train resume={last}"
    )
    rc, out, err = cli(*line.split("continue with afst-train ")[1].split())
    assert rc == 0, err
    assert f"resuming {last} (epoch 1, 64 decisions)" in out
    counters = load_checkpoint(last)["counters"]
    assert (counters["epoch"], counters["frames"]) == (4, 256)


def test_ctrl_c_before_the_first_checkpoint_says_so(tmp_path, cli, monkeypatch):
    run = tmp_path / "r"
    args = [*TINY_ARGS, "total_frames=128", f"hydra.run.dir={run}"]
    with monkeypatch.context() as m:
        _ctrl_c_in(m, 1)
        rc, _, err = _interrupted(cli, *args)
    assert rc == 130
    assert _interrupt_line(err) == (
        f"afst-train: interrupted at epoch 1; no checkpoint in {run} yet, nothing to continue; "
        "start afresh there with the same command and resume=auto"
    )
    rc, out, err = cli(*args, "resume=auto")  # as it says
    assert rc == 0, err
    assert load_checkpoint(run / "last.pt")["counters"]["epoch"] == 2


# ------------------------------------------------------------------------------ cli.log
def test_a_refused_run_leaves_no_job_log_of_its_own(tmp_path, cli):
    run = tmp_path / "r"
    rc, _, err = cli("policy_lr=-1", f"hydra.run.dir={run}")
    assert rc == 2 and "policy_lr" in err, err
    assert not (run / "cli.log").exists()


def test_a_refused_run_keeps_the_job_log_that_was_there(tmp_path, cli):
    run = tmp_path / "r"
    run.mkdir()
    (run / "config.json").write_text("{}")  # a run's folder, with its (empty) job log
    (run / "cli.log").touch()
    rc, _, err = cli("policy_lr=-1", f"hydra.run.dir={run}")
    assert rc == 2 and "policy_lr" in err, err
    rc, _, err = cli(*TINY_ARGS, f"hydra.run.dir={run}")
    assert rc == 2 and "already holds a run" in err, err
    assert (run / "cli.log").is_file()
