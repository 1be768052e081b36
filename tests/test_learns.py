"""Training learns (in the default suite, not marked slow): PPO + EGAE solves a tiny task, goals
1-1.5 m away in an empty room, within 16k decisions (about 20 s on one thread), from a success
rate of 0 before training."""

from __future__ import annotations

import math

import numpy as np
from tiny_runs import TINY_NET

from afst_rl.checkpoint import load_checkpoint
from afst_rl.episodes import run_episodes
from afst_rl.evaluation.policies import load_learned
from afst_rl.modules import NetworkSpec
from afst_rl.training.factory import make_env, scenario_kwargs
from afst_rl.training.ppo import PPOConfig, build_networks, train_ppo
from afst_rl.training.seeding import seed_everything
from afst_rl.world import GridMap

ROOM = 4.0  # [m], square, walls 0.25 m thick
RESOLUTION = 0.05  # [m/px]
CENTRE = (ROOM / 2, ROOM / 2)
# goal bearings from the start's heading [deg]: to the side or behind, never ahead, so the
# untrained policy (it drives straight ahead) passes every goal by and hits the wall
BEARINGS = (60, -60, 90, -90, 120, -120, 180, 150)


def room_tasks() -> list[tuple[float, ...]]:
    """16 tasks from the room's centre: 8 headings (every 45 deg) x 2 goals 1-1.5 m away."""
    tasks = []
    for i, heading in enumerate(range(0, 360, 45)):
        for j in range(2):
            bearing = BEARINGS[(i + 3 * j) % len(BEARINGS)]
            distance = 1.0 + 0.25 * ((i + j) % 3)
            yaw = math.radians(heading)
            toward = yaw + math.radians(bearing)
            x, y = CENTRE
            tasks.append(
                (x, y, yaw, x + distance * math.cos(toward), y + distance * math.sin(toward))
            )
    return tasks


def room_config(tmp_path) -> PPOConfig:
    """An empty room (a GridMap of zeros with a border) saved as a ROS map, its tasks as CSV."""
    cells = round(ROOM / RESOLUTION)
    wall = round(0.25 / RESOLUTION)
    occupancy = np.zeros((cells, cells), np.uint8)
    occupancy[:wall] = occupancy[-wall:] = 1
    occupancy[:, :wall] = occupancy[:, -wall:] = 1
    room = GridMap(occupancy, RESOLUTION, name="room").save_ros(tmp_path / "room.yaml")
    tasks = room_tasks()
    csv = tmp_path / "tasks.csv"
    csv.write_text(
        "x,y,yaw,goal_x,goal_y\n" + "".join(",".join(f"{v:.4f}" for v in t) + "\n" for t in tasks)
    )
    return PPOConfig(
        run_dir=str(tmp_path / "run"),
        scenario="from_map",
        map=str(room),
        tasks=str(csv),
        num_envs=16,
        frames_per_batch=512,
        total_frames=16384,  # 32 epochs; every seed tried (0-5) is at SR 1.0 by then
        policy_lr=1e-3,
        value_lr=3e-3,
        policy_iters=4,
        value_iters=4,
        minibatch_size=128,
        eval_every=32,  # validate once, after the last epoch (best.pt holds its summary)
        eval_episodes=len(tasks),  # each task once
        checkpoint_every=1000,
        progress=False,
        threads=1,
        network=NetworkSpec(**{**TINY_NET.to_dict(), "hidden": 32, "goal_hidden": 16}),
    )


def validation_records(cfg: PPOConfig, policy):
    """The validation episodes (each task once), run here on a plain env of the run's scenario."""
    env = make_env(
        cfg.scenario,
        num_envs=cfg.eval_episodes,
        seed=cfg.eval_seed,
        action=cfg.action,
        track_return=False,
        scenario_kwargs=scenario_kwargs(cfg),
    )
    return run_episodes(env, policy, cfg.eval_episodes).records


def test_ppo_learns_to_reach_near_goals_in_an_empty_room(tmp_path):
    cfg = room_config(tmp_path)
    seed_everything(cfg.seed)
    untrained, _ = build_networks(cfg)  # the weights training starts from (same seed)
    before = validation_records(cfg, untrained)
    assert len(before) == 16
    assert sum(r.arrived for r in before) == 0, before  # it drives straight into the wall

    result = train_ppo(cfg)
    assert (result["epoch"], result["frames"]) == (32, 16384)
    after = validation_records(cfg, load_learned(tmp_path / "run" / "last.pt").policy)
    success = sum(r.arrived for r in after) / len(after)
    assert success >= 0.8, [(r.index, r.arrived, r.collided, r.timeout) for r in after]
    # the run's own validation (best.pt, after the last epoch) says the same
    best = load_checkpoint(tmp_path / "run" / "best.pt")
    assert best["counters"]["epoch"] == 32
    assert best["validation"]["success_rate"] == success
    assert best["validation"]["collision_rate"] == sum(r.collided for r in after) / len(after)
