"""Fault tests (issue 9): kill -9 at random points of short training runs, each resumed; a kill
in the middle of a checkpoint save; evaluation results that do not depend on the run, the
thread count or the batch size.

The training runs are forked from the test process (no interpreter start-up), so the five
killed runs and their resumes take a few seconds in all.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import os
import random
import signal
import time

import torch
from tiny_runs import tiny_config

from afst_rl.training.checkpoint import load_checkpoint
from afst_rl.training.train import train

FORK = multiprocessing.get_context("fork")
EPOCH = 64  # decisions per epoch of the tiny runs
EVERY = 2  # checkpoint interval [epochs]


def _wait_for(path, seconds: float = 60.0) -> None:
    deadline = time.monotonic() + seconds
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.01)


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


def test_kill_9_at_random_points_then_resume(tmp_path):
    rng = random.Random(9)
    killed_in = []
    for i in range(5):
        run = tmp_path / f"run{i}"
        cfg = tiny_config(run, total_frames=EPOCH * 400, checkpoint_every=EVERY)
        child = FORK.Process(target=_train_quietly, args=(cfg,))
        child.start()
        _wait_for(run / "last.pt")
        time.sleep(rng.uniform(0.0, 1.0))
        os.kill(child.pid, signal.SIGKILL)
        child.join()
        assert child.exitcode == -signal.SIGKILL

        _assert_nothing_half_written(run)
        saved = load_checkpoint(run / "last.pt")["counters"]
        logged, _ = _logged_steps(run)
        killed_in.append(saved["epoch"])
        # at most one checkpoint interval was lost
        assert saved["frames"] <= max(logged) <= saved["frames"] + EVERY * EPOCH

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
    assert len(set(killed_in)) > 1, killed_in  # the kills did land at different points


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


def test_evaluation_is_identical_with_two_threads(tmp_path, monkeypatch):
    one = _eval_rows(tmp_path, monkeypatch, "threads1", "threads=1", "num_envs=100")
    two = _eval_rows(tmp_path, monkeypatch, "threads2", "threads=2", "num_envs=100")
    assert _without_timing(two) == _without_timing(one)
