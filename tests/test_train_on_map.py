"""Training on a user's own map (issue 24): afst-train scenario=from_map map=FILE, with random
reachable pairs or tasks=, fine-tuning a checkpoint there with init_from=, the gymnasium env on
the same map; and a checkpoint save that fails (disk full) keeps the previous one."""

from __future__ import annotations

import errno
import json

import gymnasium
import numpy as np
import pytest
import torch
from tiny_runs import TINY_ARGS

from afst_rl.checkpoint import load_checkpoint
from afst_rl.envs import GYM_ID
from afst_rl.world import GridMap, make_scenario

TINY = [*TINY_ARGS, "total_frames=64"]


@pytest.fixture(scope="module")
def own_map(tmp_path_factory):
    """A generated hybrid layout saved as a ROS map (YAML + PGM): a map of our own."""
    folder = tmp_path_factory.mktemp("map")
    return make_scenario("hybrid").layout(seed=7, layout_index=0).save_ros(folder / "room.yaml")


def test_saved_ros_map_reads_back_the_same(own_map):
    grid = make_scenario("hybrid").layout(seed=7, layout_index=0)
    back = GridMap.from_ros_yaml(own_map)
    np.testing.assert_array_equal(back.occupancy, grid.occupancy)
    assert back.resolution == grid.resolution and back.origin == grid.origin


def test_train_on_a_map_with_random_pairs_then_fine_tune_with_init_from(own_map, tmp_path, cli):
    run = tmp_path / "map_run"
    rc, _, err = cli(*TINY, "scenario=from_map", f"map={own_map}", f"hydra.run.dir={run}")
    assert rc == 0, err
    saved = json.loads((run / "config.json").read_text())
    assert (saved["scenario"], saved["map"]) == ("from_map", str(own_map))
    first = load_checkpoint(run / "last.pt")

    fine = tmp_path / "fine"
    rc, _, err = cli(
        *TINY,
        "scenario=from_map",
        f"map={own_map}",
        f"init_from={run / 'last.pt'}",
        "policy_lr=1e-12",
        "value_lr=1e-12",
        f"hydra.run.dir={fine}",
    )
    assert rc == 0, err
    tuned = load_checkpoint(fine / "last.pt")
    assert tuned["counters"]["frames"] == 64  # a fresh run: its own counters
    for k, v in first["policy"].items():  # the start's weights (a 1e-12 step moves nothing)
        torch.testing.assert_close(tuned["policy"][k], v, atol=1e-9, rtol=0)


def test_init_from_without_a_network_override_takes_the_checkpoints_network(tmp_path, cli):
    """init_from= a checkpoint of a network other than the default, with no network setting on
    the command line: the run takes the checkpoint's network (so the shipped policy fine-tunes
    whatever its size) and says so; the weights are the checkpoint's."""
    run = tmp_path / "tiny"
    rc, _, err = cli(*TINY, f"hydra.run.dir={run}")
    assert rc == 0, err
    start = load_checkpoint(run / "last.pt")
    no_network = [a for a in TINY if not a.startswith("network.")]
    fine = tmp_path / "fine"
    rc, out, err = cli(
        *no_network,
        f"init_from={run / 'last.pt'}",
        "policy_lr=1e-12",
        "value_lr=1e-12",
        f"hydra.run.dir={fine}",
    )
    assert rc == 0, err
    assert "the checkpoint's network, network.channels=[4, 4], network.hidden=16" in out
    saved = json.loads((fine / "config.json").read_text())["network"]
    assert saved == start["config"]["network"]  # every network setting, not just those printed
    tuned = load_checkpoint(fine / "last.pt")
    for k, v in start["policy"].items():
        torch.testing.assert_close(tuned["policy"][k], v, atol=1e-9, rtol=0)


def test_a_chosen_network_is_kept_and_old_checkpoints_adopt_what_they_store(tmp_path):
    """A network chosen through a group in Python (no command-line overrides to see) is not
    replaced by the checkpoint's; a checkpoint whose stored network lacks a setting of today's
    NetworkSpec (an older one) or has one it does not know gives what it stores and the
    default for the rest."""
    from afst_rl.checkpoint import save_checkpoint
    from afst_rl.training.cli import adopt_init_network, compose_train, config_from_hydra

    old = tmp_path / "old.pt"
    network = {"channels": [4, 4], "hidden": 16, "goal_hidden": 8, "retired_setting": 3}
    save_checkpoint(
        old, {"policy": {}, "arch": {}, "config": {"method": "afst", "network": network}}
    )
    mid = config_from_hydra(compose_train(["network=mid", f"init_from={old}"]))
    assert (mid.network.channels, mid.network.hidden) == ((32, 64, 64), 256)
    d = {"init_from": str(old), "network": {"channels": [8, 16, 16], "hidden": 128}}
    d["network"].update(goal_hidden=64, map_size=48, trail=False, kernels=None, stride=2)
    d["network"].update(pool=1, map_hidden=0, hidden_layers=1, goal_frames=1)
    adopt_init_network(d)
    assert d["network"]["channels"] == [4, 4] and d["network"]["hidden"] == 16
    assert d["network"]["goal_frames"] == 1 and "retired_setting" not in d["network"]


def test_tasks_file_on_a_map(own_map, tmp_path, cli):
    env = make_scenario("from_map", map=str(own_map)).episode(0, 0)
    tasks = tmp_path / "tasks.csv"
    row = ",".join(f"{v:.3f}" for v in [*env.start, *env.goal])
    tasks.write_text("x,y,yaw,goal_x,goal_y\n" + row + "\n")
    run = tmp_path / "t"
    rc, _, err = cli(
        *TINY, "scenario=from_map", f"map={own_map}", f"tasks={tasks}", f"hydra.run.dir={run}"
    )
    assert rc == 0, err


@pytest.mark.parametrize(
    "args, message",
    [
        (["scenario=from_map"], "scenario=from_map needs map="),
        (["scenario=from_map", "map=no/such.yaml"], "map YAML not found"),
        (["map=x.yaml"], "read by scenario=from_map only"),
        (["init_from=no/such.pt"], "checkpoint not found"),
        (
            ["network.hidden=32", "init_from=ROOT/checkpoints/reproduce/afst.pt"],
            "network.hidden: 128 in the",
        ),
    ],
)
def test_bad_map_or_init_from_is_refused_before_anything_is_written(tmp_path, cli, args, message):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    args = [a.replace("ROOT", str(root)) for a in args]
    run = tmp_path / "r"
    rc, _, err = cli(*TINY, *args, f"hydra.run.dir={run}")
    assert rc == 2 and message in err, err
    # nothing but Hydra's own empty job log (cli.log) is there
    written = [p for p in run.rglob("*") if p.is_file() and p.stat().st_size > 0]
    assert written == [], written


def test_gymnasium_env_and_make_vec_on_a_map(own_map):
    env = gymnasium.make(GYM_ID, scenario="from_map", scenario_kwargs={"map": str(own_map)})
    obs, info = env.reset(seed=3)
    assert obs["local_map"].shape == (1, 48, 48) and np.isfinite(obs["goal"]).all()
    env.step(env.action_space.sample())
    vec = gymnasium.make_vec(
        GYM_ID, num_envs=3, scenario="from_map", scenario_kwargs={"map": str(own_map)}
    )
    obs, _ = vec.reset(seed=3)
    assert obs["goal"].shape == (3, 2)
    vec.close()


def test_disk_full_during_a_save_keeps_the_previous_checkpoint(tmp_path, cli, monkeypatch):
    from afst_rl import checkpoint

    run = tmp_path / "r"
    rc, _, err = cli(*TINY, f"hydra.run.dir={run}")
    assert rc == 0, err
    before = (run / "last.pt").read_bytes()

    def full_disk(payload, f):
        f.write(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(checkpoint.torch, "save", full_disk)
    rc, _, err = cli(f"resume={run / 'last.pt'}", "total_frames=128")
    assert rc == 2 and "cannot write checkpoint" in err and "No space left on device" in err
    assert "the previous one is intact" in err and "Traceback" not in err
    monkeypatch.undo()
    assert (run / "last.pt").read_bytes() == before
    assert load_checkpoint(run / "last.pt")["counters"]["frames"] == 64
    assert not list(run.glob("*.tmp"))


def test_episodes_per_layout_changes_the_training_envs_only(monkeypatch):
    """episodes_per_layout=1 draws a layout per training episode; the validation set is the
    scenario's own (8 per layout), so validation SRs stay comparable across runs."""
    from tiny_runs import tiny_config

    from afst_rl.training.collect import _env_factory
    from afst_rl.training.run import evaluate_validation

    cfg = tiny_config(".", episodes_per_layout=1)
    train_env = _env_factory(cfg, 0)()
    assert train_env.base_env.scenario.episodes_per_layout == 1
    a, b = (train_env.base_env.scenario.episode(0, i).grid_map for i in (0, 1))
    assert not np.array_equal(a.occupancy, b.occupancy)  # two episodes, two layouts
    default = _env_factory(tiny_config("."), 0)().base_env.scenario
    assert default.episodes_per_layout == 8
    seen = {}

    def spy(env, policy, episodes):
        seen["per_layout"] = env.base_env.scenario.episodes_per_layout
        raise StopIteration

    monkeypatch.setattr("afst_rl.training.run.run_episodes", spy)
    with pytest.raises(StopIteration):
        evaluate_validation(cfg, policy=None)
    assert seen["per_layout"] == 8
