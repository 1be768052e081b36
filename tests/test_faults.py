"""Fault tests (issue 9): kill -9 at chosen points of short training runs (collection, the PPO
update, logging, a checkpoint save starting and one done), each resumed; a kill in the middle of
a checkpoint save; evaluation results that do not depend on the run or the batch size (nor,
for the small network, on the thread count).

The training runs are forked from the test process (no interpreter start-up), so the five
killed runs and their resumes take a few seconds in all. Each kill is made by the child
itself at its point (no sleeps, no timing): the same kill every run.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import os
import signal
from pathlib import Path

import pytest
import torch
from tiny_runs import tiny_config

from afst_rl.checkpoint import load_checkpoint
from afst_rl.training.train import train

ROOT = Path(__file__).resolve().parents[1]
FORK = multiprocessing.get_context("fork")
EPOCH = 64  # decisions per epoch of the tiny runs
EVERY = 2  # checkpoint interval [epochs]


def _logged_steps(run, name: str = "frames") -> tuple[list[int], list[str]]:
    """(steps of the whole lines, any line cut short) of a CSV scalar log."""
    text = (run / "logs" / "train" / "scalars" / f"{name}.csv").read_text()
    lines = text.splitlines(keepends=True)
    whole = [line for line in lines if line.endswith("\n")]
    return [int(line.split(",")[0]) for line in whole], [
        line for line in lines if line not in whole
    ]


def _assert_nothing_half_written(run) -> None:
    for path in run.glob("*.pt"):
        load_checkpoint(path)  # every checkpoint on disk reads
    json.loads((run / "config.json").read_text())


def _train_quietly(cfg) -> None:
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    train(cfg)


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _killed_at(cfg, where: str, epoch: int) -> None:
    """Train in this (forked) process and SIGKILL it at ``where`` of epoch ``epoch``:

    - "collected": the epoch's batch is collected, nothing learnt from it yet;
    - "learning": inside the PPO update (after EGAE, before the weights change);
    - "logging": halfway through the epoch's scalars (some written, the others not);
    - "saving": as its last.pt starts to be written (the run's previous one stays);
    - "saved": once its last.pt is complete, as the next epoch's batch comes in.
    """
    from torchrl.record.loggers.csv import CSVLogger

    from afst_rl.training import ppo

    calls = {"batches": 0, "updates": 0, "scalars": 0}
    real_stats, real_update, real_log, real_save = (
        ppo.batch_stats,
        ppo.update,
        CSVLogger.log_scalar,
        torch.save,
    )

    def batch_stats(data):
        calls["batches"] += 1
        if (where, calls["batches"]) in (("collected", epoch), ("saved", epoch + 1)):
            _die()
        return real_stats(data)

    def update(*args, **kwargs):
        calls["updates"] += 1
        if where == "learning" and calls["updates"] == epoch:
            _die()
        return real_update(*args, **kwargs)

    def log_scalar(self, name, value, step=None):
        if where == "logging" and step == epoch * EPOCH:
            calls["scalars"] += 1
            if calls["scalars"] == 4:
                _die()
        return real_log(self, name, value, step=step)

    def save(obj, f, *args, **kwargs):
        if where == "saving" and obj.get("counters", {}).get("epoch") == epoch:
            _die()
        return real_save(obj, f, *args, **kwargs)

    ppo.batch_stats, ppo.update, CSVLogger.log_scalar, torch.save = (
        batch_stats,
        update,
        log_scalar,
        save,
    )
    _train_quietly(cfg)


# (where, epoch) of each kill, and the epoch of the last.pt it leaves (a checkpoint every
# EVERY = 2 epochs): between checkpoints, at one, just before and just after one
KILLS = [
    ("collected", 3, 2),
    ("learning", 4, 2),
    ("logging", 5, 4),
    ("saving", 6, 4),
    ("saved", 6, 6),
]


@pytest.mark.parametrize("where, epoch, saved_epoch", KILLS)
def test_kill_9_at_chosen_points_then_resume(tmp_path, where, epoch, saved_epoch):
    run = tmp_path / "run"
    cfg = tiny_config(run, total_frames=EPOCH * 12, checkpoint_every=EVERY)  # killed long before
    child = FORK.Process(target=_killed_at, args=(cfg, where, epoch))
    child.start()
    child.join()
    assert child.exitcode == -signal.SIGKILL

    _assert_nothing_half_written(run)
    saved = load_checkpoint(run / "last.pt")["counters"]
    assert (saved["epoch"], saved["frames"]) == (saved_epoch, saved_epoch * EPOCH)
    logged, _ = _logged_steps(run)
    # the logs reach the last epoch that logged, at most one checkpoint interval past last.pt
    assert saved["frames"] <= max(logged) <= saved["frames"] + EVERY * EPOCH
    scalars = sorted((run / "logs" / "train" / "scalars").glob("*.csv"))
    at_kill = [p.stem for p in scalars if epoch * EPOCH in _logged_steps(run, p.stem)[0]]
    if where == "logging":  # some of the epoch's scalars are written, some are not
        assert 0 < len(at_kill) < len(scalars), at_kill
    elif where in ("saving", "saved"):  # the epoch logged everything before its save
        assert max(logged) == epoch * EPOCH and len(at_kill) >= len(scalars) - 1
    else:  # killed before the epoch logged anything
        assert max(logged) == (epoch - 1) * EPOCH and not at_kill

    result = train(
        tiny_config(
            run,
            total_frames=saved["frames"] + 2 * EPOCH,
            checkpoint_every=EVERY,
            resume=str(run / "last.pt"),
        )
    )
    # the counters continue, the optimiser too (2 minibatches per epoch)
    assert (result["epoch"], result["frames"]) == (saved["epoch"] + 2, saved["frames"] + 128)
    final = load_checkpoint(run / "last.pt")
    assert final["counters"]["epoch"] == saved["epoch"] + 2
    assert {int(s["step"]) for s in final["policy_opt"]["state"].values()} == {
        2 * (saved["epoch"] + 2)
    }
    # no temporary file left, the logs go on without a repeated step or a broken line
    assert not list(run.glob("*.tmp"))
    _assert_nothing_half_written(run)
    steps, broken = _logged_steps(run)
    assert not broken and steps == list(range(EPOCH, result["frames"] + 1, EPOCH))
    for path in (run / "logs" / "train" / "scalars").glob("*.csv"):  # every scalar, likewise
        steps_of, broken = _logged_steps(run, path.stem)
        assert not broken and steps_of == sorted(set(steps_of)), path.stem
        assert set(steps_of) <= set(steps), path.stem


def _dies_in_save(cfg) -> None:
    """Train; the second save is killed (SIGKILL) halfway through writing its file."""
    real, calls = torch.save, {"n": 0}

    def save(obj, f, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            f.write(b"PK\x03\x04 half a checkpoint")
            f.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        return real(obj, f, *args, **kwargs)

    torch.save = save
    _train_quietly(cfg)


def test_kill_9_during_a_save_leaves_the_previous_checkpoint_and_a_stray_file(tmp_path, capsys):
    run = tmp_path / "run"
    cfg = tiny_config(run, total_frames=EPOCH * 10, checkpoint_every=1)
    child = FORK.Process(target=_dies_in_save, args=(cfg,))
    child.start()
    child.join()
    assert child.exitcode == -signal.SIGKILL
    stray = list(run.glob("last.pt.*.tmp"))
    assert len(stray) == 1  # the half-written save, under its temporary name
    assert load_checkpoint(run / "last.pt")["counters"]["epoch"] == 1  # the previous one, whole
    result = train(tiny_config(run, total_frames=EPOCH * 3, resume=str(run / "last.pt")))
    assert result["epoch"] == 3
    assert not list(run.glob("*.tmp")) and f"removed {stray[0]}" in capsys.readouterr().out


# ------------------------------------------------------------------------------ evaluation
TIMING = ("planning_time", "wall_s")


def _eval_rows(tmp_path, monkeypatch, name: str, *overrides: str) -> list[dict]:
    import sys

    from afst_rl.evaluation.cli import main as eval_main

    monkeypatch.setattr(sys, "argv", ["afst-eval"])
    out = tmp_path / name
    threads = torch.get_num_threads()
    try:
        rc = eval_main(
            [
                "method=afst",
                "scenarios=[sparse]",
                "episodes=100",
                "figures=0",
                *overrides,
                f"output_dir={out}",
                f"hydra.run.dir={tmp_path / 'hydra'}",
            ]
        )
    finally:
        torch.set_num_threads(threads)
    assert rc == 0
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{c: v for c, v in r.items() if c not in TIMING} for r in rows]


def test_evaluation_is_identical_across_runs_and_batch_sizes(tmp_path, monkeypatch):
    """100 episodes of the shipped AFST policy: results.csv is the same, to the last digit,
    except the timing column, on a second run and with other batch sizes (learned policies are
    evaluated on at least 16 robots at once, where the CPU's float32 kernels give each robot
    the same numbers in any batch; num_envs=7 differed in the 4th decimal of reach time and one
    episode's outcome before that)."""
    base = _eval_rows(tmp_path, monkeypatch, "base", "threads=1", "num_envs=100")
    assert float(base[0]["success_rate"]) > 0.5
    for name, num_envs in (("again", 100), ("batch32", 32), ("batch7", 7)):
        rows = _eval_rows(tmp_path, monkeypatch, name, "threads=1", f"num_envs={num_envs}")
        assert _without_timing(rows) == _without_timing(base), name


def test_evaluation_of_the_small_network_is_identical_with_two_threads(tmp_path, monkeypatch):
    """The cpu preset's small network (the reproduction's AFST seed 0) gives the same table on
    1 and 2 threads. The mid-size network of the shipped afst.pt does not (its convolutions
    split their sums over the threads), which is why afst-eval defaults to threads=1."""
    small = f"checkpoint={ROOT / 'checkpoints' / 'reproduce' / 'afst.pt'}"
    one = _eval_rows(tmp_path, monkeypatch, "threads1", small, "threads=1", "num_envs=100")
    two = _eval_rows(tmp_path, monkeypatch, "threads2", small, "threads=2", "num_envs=100")
    assert _without_timing(two) == _without_timing(one)


def test_afst_eval_runs_on_one_thread_by_default():
    from afst_rl.evaluation.cli import compose_eval

    assert compose_eval([]).threads == 1
