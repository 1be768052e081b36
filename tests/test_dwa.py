"""DWA baseline: config validation, dynamic window, admissible choices, goal reaching, no crash."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from afst_rl import keys
from afst_rl.baselines import DWAConfig, DWAPolicy
from afst_rl.baselines.dwa import calc_distance_field, calc_dynamic_window
from afst_rl.envs import NavigationEnv
from afst_rl.episodes import run_episodes
from afst_rl.sim.kinematics import arc_xy
from afst_rl.sim.local_map import FOOTPRINT, FREE, HIT, UNKNOWN
from afst_rl.world import FromMap, GridMap

SIZE, CELL = 48, 0.125
CENTRE = (SIZE - 1) / 2
INTERP = 0.02  # [m] bilinear interpolation error allowed on the policy's distance field


# ------------------------------------------------------------------------------- helpers
def cell_of(x: float, y: float) -> tuple[int, int]:
    """(row, col) of the local-map cell holding robot-frame point (x forward, y left) [m]."""
    return int(math.floor(SIZE / 2 - x / CELL)), int(math.floor(SIZE / 2 - y / CELL))


def hand_map(points) -> torch.Tensor:
    """[1, 48, 48] local map: seen-free ahead, unknown behind, the footprint, and HIT cells
    holding the given robot-frame points [m]."""
    forward = (CENTRE - torch.arange(SIZE, dtype=torch.float32))[:, None] * CELL
    left = (CENTRE - torch.arange(SIZE, dtype=torch.float32))[None, :] * CELL
    level = torch.where(forward > 0, FREE, UNKNOWN).expand(SIZE, SIZE).clone()
    level[torch.hypot(forward, left) <= 0.17] = FOOTPRINT
    for x, y in points:
        level[cell_of(x, y)] = HIT
    return level[None]


def segment(x0: float, y0: float, x1: float, y1: float, step: float = 0.03) -> list:
    n = max(2, int(math.hypot(x1 - x0, y1 - y0) / step) + 1)
    return [(x0 + (x1 - x0) * k / (n - 1), y0 + (y1 - y0) * k / (n - 1)) for k in range(n)]


def hit_centres(local_map: torch.Tensor) -> torch.Tensor:
    """[K, 2] robot-frame centres of the HIT cells of one [1, 48, 48] map [m]."""
    rc = (local_map[0] >= HIT - 1e-3).nonzero().float()
    return torch.stack([(CENTRE - rc[:, 0]) * CELL, (CENTRE - rc[:, 1]) * CELL], dim=-1)


def predicted_clearance(v, w, obstacles: torch.Tensor, cfg: DWAConfig) -> torch.Tensor:
    """Exact smallest distance [m] of each prediction (v, w [M]) to obstacle points [K, 2],
    enumerated here independently of the policy with arc_xy over predict_time."""
    v = torch.as_tensor(v, dtype=torch.float32).reshape(-1)
    w = torch.as_tensor(w, dtype=torch.float32).reshape(-1)
    steps = round(cfg.predict_time / cfg.sim_dt)
    t = (torch.arange(1, steps + 1) * cfg.sim_dt).expand(len(v), -1)
    xy = arc_xy(torch.zeros(len(v), 3), v, w, t)  # [M, T, 2]
    if len(obstacles) == 0:
        return torch.full((len(v),), math.inf)
    return torch.cdist(xy.reshape(-1, 2), obstacles).reshape(len(v), steps, -1).amin((1, 2))


def samples_from_rest(cfg: DWAConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """All (v, w) samples of the window of a robot at rest, [S] each."""
    v_hi = min(cfg.max_lin_vel, cfg.max_lin_acc * cfg.control_period)
    w_hi = min(cfg.max_ang_vel, cfg.max_ang_acc * cfg.control_period)
    v, w = torch.meshgrid(
        torch.linspace(0, v_hi, cfg.v_samples),
        torch.linspace(-w_hi, w_hi, cfg.w_samples),
        indexing="ij",
    )
    return v.reshape(-1), w.reshape(-1)


def observation(maps: torch.Tensor, goals, decisions=0) -> TensorDict:
    n = maps.shape[0]
    return TensorDict(
        {
            keys.LOCAL_MAP: maps.reshape(n, 1, SIZE, SIZE),
            keys.GOAL: torch.as_tensor(goals, dtype=torch.float32).reshape(n, 2),
            keys.DECISIONS: torch.full((n, 1), decisions, dtype=torch.int64),
        },
        batch_size=[n],
    )


def room(size: float = 8.0, res: float = 0.05, walls=()) -> GridMap:
    """Square room with 0.1 m border walls and extra walls (x0, y0, x1, y1) [m]."""
    n = int(round(size / res))
    occ = np.zeros((n, n), np.uint8)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = 1
    for x0, y0, x1, y1 in walls:
        occ[
            n - int(round(y1 / res)) : n - int(round(y0 / res)),
            int(round(x0 / res)) : int(round(x1 / res)),
        ] = 1
    return GridMap(occ, res, name="room")


# ------------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"max_lin_vel": 0.0}, "max_lin_vel must be > 0"),
        ({"max_ang_acc": -1.0}, "max_ang_acc must be > 0"),
        ({"predict_time": float("nan")}, "predict_time must be finite"),
        ({"control_period": "0.4"}, "control_period must be a number"),
        ({"safety_margin": -0.01}, "safety_margin must be >= 0"),
        ({"velocity_weight": -1.0}, "velocity_weight must be >= 0"),
        ({"v_samples": 1}, "v_samples must be an integer >= 2"),
        ({"w_samples": 5.0}, "w_samples must be an integer >= 2"),
        ({"sim_dt": 4.0}, "sim_dt"),
        ({"clearance_cap": 0.05}, "clearance_cap"),
        (
            {
                "heading_weight": 0,
                "clearance_weight": 0,
                "velocity_weight": 0,
                "distance_weight": 0,
            },
            "at least one of the score weights",
        ),
    ],
)
def test_config_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DWAConfig(**kwargs)


def test_config_defaults_are_the_paper_values():
    cfg = DWAConfig()
    assert cfg.predict_time == 3.0  # the paper's fixed forward simulation time
    assert (cfg.max_lin_vel, cfg.max_ang_vel, cfg.robot_radius) == (0.6, 0.9, 0.17)
    with pytest.raises(TypeError):
        DWAConfig(no_such_field=1)  # what afst-eval reports for a mistyped dwa.<field>=


# ------------------------------------------------------------------------------- window
def test_dynamic_window_is_clipped_to_the_limits():
    cfg = DWAConfig()
    v = torch.tensor([0.0, 0.3, 0.6])
    w = torch.tensor([0.0, -0.9, 0.5])
    v_lo, v_hi, w_lo, w_hi = calc_dynamic_window(v, w, cfg)
    dv, dw = cfg.max_lin_acc * cfg.control_period, cfg.max_ang_acc * cfg.control_period
    torch.testing.assert_close(v_lo, torch.tensor([0.0, max(0.0, 0.3 - dv), 0.6 - dv]))
    torch.testing.assert_close(v_hi, torch.tensor([dv, min(0.6, 0.3 + dv), 0.6]))
    torch.testing.assert_close(w_lo, torch.tensor([-dw, -0.9, 0.5 - dw]))
    torch.testing.assert_close(w_hi, torch.tensor([dw, -0.9 + dw, 0.9]))


def test_velocity_state_and_reset_on_new_episode():
    cfg = DWAConfig()
    policy = DWAPolicy(cfg)
    empty = hand_map([])[None]
    td = policy(observation(empty, [[5.0, 0.0]], decisions=0))
    action = td[keys.ACTION]
    assert action.dtype == torch.float32 and action.shape == (1, 3)
    step = cfg.max_lin_acc * cfg.control_period
    assert action[0, 0].item() == pytest.approx(step)  # from rest: one acceleration step
    assert action[0, 2].item() == pytest.approx(cfg.control_period)
    assert policy(observation(empty, [[5.0, 0.0]], 1))[keys.ACTION][0, 0].item() == pytest.approx(
        cfg.max_lin_vel
    )
    # decisions == 0 marks a new episode: back to rest
    assert policy(observation(empty, [[5.0, 0.0]], 0))[keys.ACTION][0, 0].item() == pytest.approx(
        step
    )
    # another batch size starts every robot from rest
    out = policy(observation(empty.expand(3, -1, -1, -1), [[5.0, 0.0]] * 3, 7))[keys.ACTION]
    assert out.shape == (3, 3)
    torch.testing.assert_close(out[:, 0], torch.full((3,), step))


# ------------------------------------------------------------------------------- admissibility
SCENES = {
    # goal straight through a wall 0.9 m ahead that leaves a gap on the left
    "wall_gap_left": (segment(0.9, -1.5, 0.9, 0.35) + segment(0.9, 0.95, 0.9, 1.5), (3.0, 0.0)),
    # a box just right of the straight line to a goal ahead
    "box_right": (
        segment(0.6, -0.05, 0.6, -0.6)
        + segment(0.6, -0.05, 1.2, -0.05)
        + segment(1.2, -0.05, 1.2, -0.6),
        (2.5, -0.3),
    ),
    # a corridor 0.8 m wide turning right, goal beyond its far wall
    "corridor": (
        segment(0.3, 0.4, 2.0, 0.4) + segment(0.3, -0.4, 0.9, -0.4) + segment(1.6, -0.4, 1.6, -2.0),
        (1.2, -2.0),
    ),
    # a post right in front, goal behind it
    "post": (
        segment(0.5, -0.1, 0.5, 0.1) + segment(0.5, 0.1, 0.7, 0.1) + segment(0.5, -0.1, 0.7, -0.1),
        (2.0, 0.0),
    ),
}


def test_never_picks_a_colliding_command_when_a_safe_one_exists():
    cfg = DWAConfig()
    names = list(SCENES)
    maps = torch.stack([hand_map(SCENES[k][0]) for k in names])
    goals = [SCENES[k][1] for k in names]
    action = DWAPolicy(cfg)(observation(maps, goals))[keys.ACTION]
    v_all, w_all = samples_from_rest(cfg)
    need = cfg.robot_radius + cfg.safety_margin
    for i, name in enumerate(names):
        obstacles = hit_centres(maps[i])
        clear = predicted_clearance(v_all, w_all, obstacles, cfg)
        moving = v_all > 0
        assert ((clear >= need + INTERP) & moving).any(), f"{name}: the scene has no safe sample"
        assert ((clear < need) & moving).any(), f"{name}: the scene has no colliding sample"
        v, w = action[i, 0].item(), action[i, 1].item()
        assert v > 0, f"{name}: stopped although safe samples exist"
        own = predicted_clearance([v], [w], obstacles, cfg).item()
        assert own >= need - INTERP, (
            f"{name}: chose (v={v:.2f}, w={w:.2f}) with clearance {own:.3f} m"
        )


def test_chosen_commands_are_admissible_on_real_observations():
    cfg = DWAConfig()
    env = NavigationEnv("dense", num_envs=8, seed=3)
    policy = DWAPolicy(cfg)
    td = env.reset()
    need = cfg.robot_radius + cfg.safety_margin
    checked = 0
    for _ in range(12):
        td = policy(td)
        action = td[keys.ACTION]
        field = calc_distance_field(
            td[keys.LOCAL_MAP], CELL, cfg.shadow_range, cfg.shadow_offset
        )  # the policy's own field, only to skip starts inside the margin
        for i in range(env.num_envs):
            v, w = action[i, 0].item(), action[i, 1].item()
            here = field[i, 0, SIZE // 2 - 1 : SIZE // 2 + 1, SIZE // 2 - 1 : SIZE // 2 + 1].mean()
            if v == 0 or here < need:  # turning on the spot, or a start inside the margin
                continue
            own = predicted_clearance([v], [w], hit_centres(td[keys.LOCAL_MAP][i]), cfg).item()
            assert own >= need - INTERP
            checked += 1
        td = env.step(td)[keys.NEXT]
        assert not td[keys.COLLISION].any()
        if td[keys.DONE].any():
            td = td.clone(False)
            td["_reset"] = td[keys.DONE].clone()
            td = env.reset(td)
    assert checked > 30


def test_turns_on_the_spot_towards_the_goal_when_nothing_is_admissible():
    cfg = DWAConfig()
    ring = [
        (0.3 * math.cos(a), 0.3 * math.sin(a)) for a in np.linspace(-math.pi / 2, math.pi / 2, 60)
    ]
    maps = torch.stack([hand_map(ring), hand_map(ring)])
    v_all, w_all = samples_from_rest(cfg)
    clear = predicted_clearance(v_all, w_all, hit_centres(maps[0]), cfg)
    assert (clear[v_all > 0] < cfg.robot_radius + cfg.safety_margin).all()
    action = DWAPolicy(cfg)(observation(maps, [[1.0, 2.0], [1.0, -2.0]]))[keys.ACTION]
    torch.testing.assert_close(action[:, 0], torch.zeros(2))
    torch.testing.assert_close(action[:, 1], torch.tensor([cfg.max_ang_vel, -cfg.max_ang_vel]))


# ------------------------------------------------------------------------------- closed loop
def test_reaches_the_goal_in_an_empty_room():
    tasks = [
        [1.5, 1.5, 0.0, 6.5, 6.0],  # goal ahead-left
        [6.5, 1.5, 0.0, 1.5, 6.5],  # goal behind: turn around first
        [4.0, 4.0, 1.57, 4.0, 1.0],  # goal straight behind
    ]
    env = NavigationEnv(FromMap(room(), tasks=tasks), num_envs=3, seed=0)
    summary = run_episodes(env, DWAPolicy(DWAConfig()), 3)
    assert summary.success_rate == 1.0
    assert max(r.decisions for r in summary.records) < env.max_decisions


def test_stops_short_of_a_wall_with_the_goal_behind_it():
    # a wall across the room at x = 4 m with a gap only at the top; the goal is right behind it
    grid = room(walls=[(3.95, 0.0, 4.05, 6.6)])
    env = NavigationEnv(FromMap(grid, start=[2.5, 3.0, 0.0], goal=[5.5, 3.0]), num_envs=1)
    policy = DWAPolicy(DWAConfig())
    td = env.reset()
    closest = math.inf
    for _ in range(80):
        td = env.step(policy(td))[keys.NEXT]
        assert not td[keys.COLLISION].any()
        assert not td[keys.DONE].any()
        closest = min(closest, 3.95 - td[keys.POSE][0, 0].item())
    assert 0.17 <= closest < 0.6  # it approached the wall but never touched it


def test_afst_eval_dwa_settings_are_the_dataclass():
    """afst-eval's dwa.* settings are DWAConfig's fields and defaults (no YAML copy to drift);
    an override is typed and reaches DWAConfig, an unknown field is refused when composing."""
    from hydra.errors import ConfigCompositionException

    from afst_rl.evaluation.cli import compose_eval

    composed = compose_eval([]).dwa
    assert set(composed) == {f.name for f in fields(DWAConfig)}
    assert DWAConfig(**composed) == DWAConfig()
    changed = DWAConfig(**compose_eval(["dwa.predict_time=2", "dwa.v_samples=5"]).dwa)
    assert changed.predict_time == 2.0 and isinstance(changed.predict_time, float)
    assert changed.v_samples == 5
    with pytest.raises(ConfigCompositionException):
        compose_eval(["dwa.predict_tim=2.0"])
