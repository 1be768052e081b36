"""A run folder's claims (issue 36, section 4): a map run names its map and tasks by absolute
path with their content hashes, so a resume on another file of the same name is refused; and a
run folder is trained by one process at a time (its run.lock)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest
from tiny_runs import TINY_ARGS, tiny_config

from afst_rl.checkpoint import load_checkpoint
from afst_rl.training.run_lock import LOCK_NAME, RunBusyError
from afst_rl.training.train import train
from afst_rl.world import make_scenario

TINY = [*TINY_ARGS, "total_frames=64"]


def _save_map(folder, seed: int):
    folder.mkdir(parents=True, exist_ok=True)
    return make_scenario("hybrid").layout(seed=seed, layout_index=0).save_ros(folder / "room.yaml")


def test_a_resume_on_another_map_of_the_same_name_is_refused(tmp_path, cli, monkeypatch):
    first, other = tmp_path / "first", tmp_path / "other"
    original = _save_map(first, seed=7)
    _save_map(other, seed=8)  # other/room.yaml: another map under the same relative name
    run = tmp_path / "run"
    monkeypatch.chdir(first)
    rc, _, err = cli(*TINY, "scenario=from_map", "map=room.yaml", f"hydra.run.dir={run}")
    assert rc == 0, err
    saved = json.loads((run / "config.json").read_text())
    assert saved["map"] == str(original.resolve())  # not "room.yaml"
    assert len(saved["map_sha256"]) == 64
    assert load_checkpoint(run / "last.pt")["config"]["map_sha256"] == saved["map_sha256"]

    monkeypatch.chdir(other)
    last = run / "last.pt"
    rc, _, err = cli(f"resume={last}", "map=room.yaml", "total_frames=128")
    assert rc == 2
    assert "began on another map" in err and str(original.resolve()) in err, err
    assert str((other / "room.yaml").resolve()) in err and f"init_from={last}" in err, err
    assert load_checkpoint(last)["counters"]["frames"] == 64  # nothing trained

    rc, _, err = cli(f"resume={last}", f"map={original}", "total_frames=128")
    assert rc == 0, err  # the original file, named from here
    rc, _, err = cli(f"resume={last}", "total_frames=192")
    assert rc == 0, err  # the run's own (absolute) map, from another folder
    assert load_checkpoint(last)["counters"]["frames"] == 192
    assert json.loads((run / "config.json").read_text())["map"] == str(original.resolve())


def test_a_resume_on_a_tasks_file_of_other_content_is_refused(tmp_path):
    own_map = _save_map(tmp_path / "map", seed=7)
    env = make_scenario("from_map", map=str(own_map)).episode(0, 0)
    tasks = tmp_path / "tasks.csv"
    row = ",".join(f"{v:.3f}" for v in [*env.start, *env.goal])
    tasks.write_text("x,y,yaw,goal_x,goal_y\n" + row + "\n")
    run = tmp_path / "run"
    kw = dict(scenario="from_map", map=str(own_map), tasks=str(tasks))
    train(tiny_config(run, total_frames=64, **kw))
    assert json.loads((run / "config.json").read_text())["tasks_sha256"]
    tasks.write_text("x,y,yaw,goal_x,goal_y\n" + row + "\n" + row + "\n")
    resumed = tiny_config(run, total_frames=128, resume=str(run / "last.pt"), **kw)
    with pytest.raises(Exception, match="began on another tasks file"):
        train(resumed)


def _lock(run, pid: int, host: str | None = None) -> None:
    run.mkdir(parents=True, exist_ok=True)
    holder = {"pid": pid, "host": host or socket.gethostname()}
    (run / LOCK_NAME).write_text(json.dumps(holder))


def test_a_run_folder_that_another_live_process_trains_is_refused(tmp_path, cli):
    run = tmp_path / "run"
    train(tiny_config(run, total_frames=64))
    sleeper = subprocess.Popen(["sleep", "60"])
    try:
        _lock(run, sleeper.pid)
        rc, _, err = cli(f"resume={run / 'last.pt'}", "total_frames=128")
        assert rc == 2
        assert f"{run} is being trained by process {sleeper.pid} ({LOCK_NAME}); wait" in err, err
        with pytest.raises(RunBusyError, match=f"process {sleeper.pid}"):
            train(tiny_config(run, total_frames=128, resume=str(run / "last.pt")))
        assert load_checkpoint(run / "last.pt")["counters"]["frames"] == 64
        assert (run / LOCK_NAME).is_file()  # the other process's lock stays
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_stale_lock_is_cleared_and_said_and_the_run_proceeds(tmp_path, capsys):
    run = tmp_path / "run"
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # its PID no longer runs
    _lock(run, gone.pid)
    train(tiny_config(run, total_frames=64))
    out = capsys.readouterr().out
    assert f"removed {run / LOCK_NAME}, left by process {gone.pid}" in out
    assert load_checkpoint(run / "last.pt")["counters"]["frames"] == 64
    assert not (run / LOCK_NAME).exists()


def test_the_lock_is_gone_after_a_run_and_after_a_run_that_raised(tmp_path, monkeypatch):
    from afst_rl.training import loop
    from afst_rl.training.ppo import train_ppo

    run = tmp_path / "run"
    seen = []

    def look(_metrics):
        seen.append(json.loads((run / LOCK_NAME).read_text())["pid"])

    train_ppo(tiny_config(run, total_frames=64), on_epoch=look)
    assert seen == [os.getpid()] and not (run / LOCK_NAME).exists()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(loop, "make_collector", boom)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(run, total_frames=128, resume=str(run / "last.pt")))
    assert not (run / LOCK_NAME).exists()
