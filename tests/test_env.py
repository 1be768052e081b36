"""NavigationEnv (TorchRL) and the gymnasium view: specs, modes, seeding, resets, rewards, actions."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs.utils import check_env_specs, step_mdp

import afst_rl
from afst_rl import keys
from afst_rl.envs import GYM_ID, NavigationEnv
from afst_rl.world import FromMap, GridMap, make_scenario

MAPS = Path(afst_rl.__file__).parent / "assets" / "maps"
OBS_KEYS = (keys.LOCAL_MAP, keys.GOAL, keys.POSE, keys.GOAL_WORLD, keys.EPISODE)


def open_env(tasks, **kwargs) -> NavigationEnv:
    """One robot per task row (x, y, yaw, goal_x, goal_y) on an empty 10 x 10 m map."""
    grid = GridMap(np.zeros((200, 200), np.uint8), 0.05, name="open")
    return NavigationEnv(FromMap(grid, tasks=tasks), num_envs=len(tasks), **kwargs)


FAR = [5.0, 5.0, 0.0, 0.5, 9.5]  # goal behind and 6.4 m away: no arrival within one decision


def actions(*rows) -> torch.Tensor:
    return torch.tensor(rows, dtype=torch.float32)


def step(env: NavigationEnv, td, action: torch.Tensor):
    td = td.clone()
    td[keys.ACTION] = action
    return env.step(td)[keys.NEXT]


# ---------------------------------------------------------------------------------- specs


@pytest.mark.parametrize("mode", ["mode1", "mode2"])
@pytest.mark.parametrize("scenario", ["sparse", "dense", "spiral", "zigzag", "hybrid", "from_map"])
def test_check_env_specs(scenario, mode):
    kwargs = {}
    if scenario == "from_map":
        kwargs["scenario_kwargs"] = {"grid_map": GridMap.from_ros_yaml(MAPS / "lse_arena.yaml")}
    env = NavigationEnv(scenario, num_envs=3, mode=mode, **kwargs)
    check_env_specs(env, seed=0)
    td = env.rollout(5, break_when_any_done=False)
    assert td.batch_size == (3, 5)
    assert td[keys.NEXT, keys.LOCAL_MAP].shape == (3, 5, 1, 48, 48)
    assert td[keys.NEXT, keys.DURATION].shape == (3, 5, 1)


def test_gymnasium_env():
    env = gymnasium.make(GYM_ID, scenario="sparse")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert set(obs) == {keys.LOCAL_MAP, keys.GOAL}
    np.testing.assert_allclose(env.action_space.high, [0.6, 0.9, 4.0])
    np.testing.assert_allclose(env.action_space.low, [0.0, -0.9, 0.0])
    obs2, reward, terminated, truncated, info = env.step(np.array([0.0, 0.5, 0.5], np.float32))
    assert isinstance(reward, float) and isinstance(terminated, bool) and not terminated
    assert info[keys.DURATION] == pytest.approx(0.5)  # turning on the spot never collides
    assert reward == pytest.approx(-12 * 0.5 - 10 * 0.4, abs=1e-4)  # no progress, no event
    assert env.observation_space.contains(obs2)
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(again[keys.LOCAL_MAP], obs[keys.LOCAL_MAP])
    np.testing.assert_array_equal(again[keys.GOAL], obs[keys.GOAL])


def test_gymnasium_render():
    env = gymnasium.make(GYM_ID, scenario="spiral", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.3, 0.0, 1.0], np.float32))
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


# ---------------------------------------------------------------------------------- modes


@pytest.mark.parametrize("mode", ["mode1", "mode2"])
def test_executed_duration(mode):
    env = open_env([FAR, FAR, FAR, FAR], mode=mode)
    td = env.reset()
    d = torch.tensor([0.05, 0.1, 0.7, 4.0])
    nxt = step(env, td, torch.stack([torch.full((4,), 0.3), torch.full((4,), 0.2), d], -1))
    expected = torch.minimum(d, torch.tensor(0.1)) if mode == "mode2" else d
    torch.testing.assert_close(nxt[keys.DURATION][:, 0], expected)
    torch.testing.assert_close(nxt[keys.SIM_TIME][:, 0], expected)
    torch.testing.assert_close(nxt[keys.PATH_LENGTH][:, 0], 0.3 * expected)
    assert not nxt[keys.DONE].any()


def test_default_max_decisions():
    assert NavigationEnv("sparse").max_decisions == 200
    assert NavigationEnv("sparse", mode="mode2").max_decisions == 800  # 200 * 0.4 / 0.1


# ---------------------------------------------------------------------------------- seeding


def run(env: NavigationEnv, steps: int = 12):
    gen = torch.Generator().manual_seed(42)

    def policy(td):
        a = torch.rand(env.num_envs, 3, generator=gen)
        td[keys.ACTION] = a * torch.tensor([0.6, 1.8, 1.5]) - torch.tensor([0.0, 0.9, 0.0])
        return td

    return env.rollout(steps, policy, break_when_any_done=False)


def test_same_seed_same_rollout():
    a = run(NavigationEnv("dense", num_envs=3, seed=5))
    b = run(NavigationEnv("dense", num_envs=3, seed=5))
    for key in (*OBS_KEYS, keys.REWARD, keys.DURATION, keys.DONE):
        torch.testing.assert_close(a[keys.NEXT, key], b[keys.NEXT, key], atol=0, rtol=0)
    torch.testing.assert_close(a[keys.ACTION], b[keys.ACTION], atol=0, rtol=0)
    # the rollout does something: robots move and collect rewards
    assert (a[keys.NEXT, keys.PATH_LENGTH] > 0).any()


def test_different_seed_differs():
    a = run(NavigationEnv("dense", num_envs=3, seed=5), steps=2)
    b = run(NavigationEnv("dense", num_envs=3, seed=6), steps=2)
    assert not torch.equal(a[keys.POSE], b[keys.POSE])
    assert not torch.equal(a[keys.LOCAL_MAP], b[keys.LOCAL_MAP])


def test_episode_stream_matches_scenario():
    env = NavigationEnv("zigzag", num_envs=3, seed=7)
    td = env.reset()
    scenario = make_scenario("zigzag")
    for i in range(3):
        ep = scenario.episode(7, i)
        np.testing.assert_allclose(td[keys.POSE][i].numpy(), ep.start, atol=1e-6)
        np.testing.assert_allclose(td[keys.GOAL_WORLD][i].numpy(), ep.goal, atol=1e-6)
        assert td[keys.EPISODE][i, 0] == i
    env.set_seed(7)  # re-seeding restarts the stream
    td2 = env.reset()
    torch.testing.assert_close(td2[keys.POSE], td[keys.POSE])


# ---------------------------------------------------------------------------------- reset


def test_partial_reset():
    env = NavigationEnv("sparse", num_envs=3, seed=1)
    twin = NavigationEnv("sparse", num_envs=3, seed=1)  # the same, never partially reset
    move = actions([0.3, 0.1, 0.5], [0.3, -0.1, 0.5], [0.2, 0.0, 0.5])
    obs = step_mdp(env.step(env.reset().set(keys.ACTION, move)))
    obs_twin = step_mdp(twin.step(twin.reset().set(keys.ACTION, move)))
    before = obs.clone()
    obs["_reset"] = torch.tensor([[False], [True], [False]])
    reset = env.reset(obs)
    keep = [0, 2]
    for key in OBS_KEYS:
        torch.testing.assert_close(reset[key][keep], before[key][keep], atol=0, rtol=0)
    ep = make_scenario("sparse").episode(1, 3)  # episodes 0..2 went to robots 0..2
    assert reset[keys.EPISODE][:, 0].tolist() == [0, 3, 2]
    np.testing.assert_allclose(reset[keys.POSE][1].numpy(), ep.start, atol=1e-6)
    np.testing.assert_allclose(reset[keys.GOAL_WORLD][1].numpy(), ep.goal, atol=1e-6)
    assert not torch.equal(reset[keys.LOCAL_MAP][1], before[keys.LOCAL_MAP][1])
    assert reset[keys.DECISIONS][1, 0] == 0 and reset[keys.SIM_TIME][1, 0] == 0
    assert reset[keys.DECISIONS][0, 0] == 1
    assert not reset[keys.DONE].any()
    # the robots that were not reset go on exactly as in the env that was never reset
    go = actions([0.4, 0.3, 0.8], [0.4, 0.3, 0.8], [0.4, 0.3, 0.8])
    after = env.step(reset.set(keys.ACTION, go))
    after_twin = twin.step(obs_twin.set(keys.ACTION, go))
    for key in (*OBS_KEYS, keys.REWARD, keys.DURATION, keys.SIM_TIME, keys.DECISIONS):
        a, b = after[keys.NEXT, key][keep], after_twin[keys.NEXT, key][keep]
        torch.testing.assert_close(a, b, atol=0, rtol=0)
    # the next reset of robot 0 takes the next index of the stream, 4
    obs = step_mdp(after).set("_reset", torch.tensor([[True], [False], [False]]))
    assert env.reset(obs)[keys.EPISODE][:, 0].tolist() == [4, 3, 2]


@pytest.mark.parametrize(
    "mask, column, drop_done",
    [
        ([False, True, False, True], True, False),
        ([False, True, False, True], False, False),  # a [N] mask
        ([False, True, False, True], True, True),  # an input without done entries
        ([False, False, False, False], True, False),
        ([True, True, True, True], True, False),
    ],
)
def test_partial_reset_merges_as_torchrl_does(mask, column, drop_done):
    """The env's own merge of a reset gives what torchrl's generic masked merge gives, when the
    input holds the env's current state (as a step's output does): the robots not reset keep
    their step outcome (here one flagged as collided), entries the reset does not produce (an
    extra one) are zeroed on the reset rows, and tensors handed out earlier stay unchanged."""
    import warnings

    from torchrl.envs import EnvBase

    env = NavigationEnv("sparse", num_envs=4, seed=2)
    twin = NavigationEnv("sparse", num_envs=4, seed=2)
    move = actions(*[[0.3, 0.2 * i - 0.3, 0.6] for i in range(4)])
    obs = step_mdp(env.step(env.reset().set(keys.ACTION, move)))
    obs_twin = step_mdp(twin.step(twin.reset().set(keys.ACTION, move)))
    reset = torch.tensor(mask)[:, None] if column else torch.tensor(mask)
    for td in (obs, obs_twin):
        td.set("_reset", reset.clone()).set("extra", torch.arange(4.0)[:, None] + 1)
        td.set(keys.COLLISION, torch.tensor([[True], [False], [False], [False]]))
        if drop_done:
            del td[keys.DONE]
    handed_out = obs[keys.LOCAL_MAP]
    before = handed_out.clone()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torchrl's warning about a partial reset without "done"
        ours = env.reset(obs)
        reference = EnvBase._reset_proc_data(twin, obs_twin, twin._reset(obs_twin))
    assert set(ours.keys()) == set(reference.keys()) and "_reset" not in ours.keys()
    for key in reference.keys():
        torch.testing.assert_close(ours[key], reference[key], atol=0, rtol=0, msg=key)
    torch.testing.assert_close(handed_out, before, atol=0, rtol=0)
    if not all(mask):
        assert ours[keys.COLLISION][0, 0]  # robot 0 was not reset: its outcome stays


def test_auto_reset_in_rollout():
    """A robot that collides is reset by rollout and gets the next episode index."""
    env = open_env([[5.0, 5.0, 0.0, 0.5, 9.5], [9.5, 5.0, 0.0, 0.5, 9.5]])
    move = actions([0.1, 0.0, 0.5], [0.6, 0.0, 4.0])  # robot 1 drives into the map edge
    td = env.rollout(3, lambda td: td.set(keys.ACTION, move), break_when_any_done=False)
    collision = td[keys.NEXT, keys.COLLISION][..., 0]
    assert collision.tolist() == [[False, False, False], [True, False, False]]
    # robot 1 collided in its first step; its next episode (2) runs task 2 mod 2 = 0
    assert td[keys.EPISODE][:, :, 0].tolist() == [[0, 0, 0], [1, 2, 2]]
    torch.testing.assert_close(td[keys.POSE][1, 1], torch.tensor([5.0, 5.0, 0.0]))


# ---------------------------------------------------------------------------------- truncation


def test_truncation_at_max_decisions():
    env = open_env([FAR, FAR], max_decisions=3)
    td = env.reset()
    flags = []
    for _ in range(3):
        nxt = step(env, td, actions([0.0, 0.0, 0.4], [0.0, 0.0, 0.4]))
        flags.append((nxt[keys.TRUNCATED][0, 0].item(), nxt[keys.DONE][0, 0].item()))
        assert not nxt[keys.TERMINATED].any()
        td = step_mdp(td.clone().update({keys.NEXT: nxt}))
    assert flags == [(False, False), (False, False), (True, True)]
    assert nxt[keys.DECISIONS][0, 0] == 3
    torch.testing.assert_close(nxt[keys.SIM_TIME][:, 0], torch.full((2,), 1.2))
    torch.testing.assert_close(nxt[keys.POSE], env.reset()[keys.POSE])  # never moved
    td = env.rollout(10, lambda td: td.set(keys.ACTION, torch.zeros(2, 3)))
    assert td.shape == (2, 3)  # stops at the first done


def test_truncation_at_max_sim_time():
    env = open_env([FAR], max_sim_time=1.0)
    td = env.reset()
    nxt = step(env, td, actions([0.0, 0.5, 0.6]))
    assert not nxt[keys.TRUNCATED].any()
    nxt = step(env, step_mdp(td.clone().update({keys.NEXT: nxt})), actions([0.0, 0.5, 0.6]))
    assert nxt[keys.TRUNCATED].all() and nxt[keys.DONE].all()


# ---------------------------------------------------------------------------------- reward


def test_reward_formula():
    """One step with a free move, an arrival and a collision, recomputed from the poses."""
    wall_grid = np.zeros((200, 200), np.uint8)
    wall_grid[:, 160:] = 1  # wall face at x = 8.0 m
    grid = GridMap(wall_grid, 0.05)
    tasks = [
        [2.0, 2.0, 0.3, 2.0, 9.0],  # drives, no event
        [2.0, 5.0, 0.0, 3.5, 5.0],  # goal 1.5 m ahead: arrives
        [6.5, 8.0, 0.0, 1.0, 1.0],  # wall 1.5 m ahead: collides
    ]
    env = NavigationEnv(FromMap(grid, tasks=tasks), num_envs=3)
    td = env.reset()
    nxt = step(env, td, actions([0.4, 0.5, 2.0], [0.6, 0.0, 4.0], [0.6, 0.0, 4.0]))
    assert nxt[keys.ARRIVAL][:, 0].tolist() == [False, True, False]
    assert nxt[keys.COLLISION][:, 0].tolist() == [False, False, True]
    assert nxt[keys.TERMINATED][:, 0].tolist() == [False, True, True]
    goal = td[keys.GOAL_WORLD].double()
    before = (goal - td[keys.POSE][:, :2].double()).norm(dim=-1)
    after = (goal - nxt[keys.POSE][:, :2].double()).norm(dim=-1)
    tau = nxt[keys.DURATION][:, 0].double()
    arrival = nxt[keys.ARRIVAL][:, 0].double()
    collision = nxt[keys.COLLISION][:, 0].double()
    expected = 200 * (before - after) + 500 * arrival - 500 * collision - 12 * tau - 10 * 0.4
    torch.testing.assert_close(nxt[keys.REWARD][:, 0].double(), expected, atol=1e-3, rtol=0)
    assert tau[0] == pytest.approx(2.0) and tau[1] < 4.0 and tau[2] < 4.0
    assert after[1] <= 0.3 + 1e-3  # inside the goal radius
    assert 8.0 - nxt[keys.POSE][2, 0].item() == pytest.approx(0.17, abs=0.01)  # at the wall


# ---------------------------------------------------------------------------------- actions


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_action_raises(bad):
    env = open_env([FAR, FAR])
    td = env.reset()
    action = actions([0.3, 0.0, 1.0], [0.3, 0.0, 1.0])
    action[1, 2] = bad
    with pytest.raises(ValueError, match=r"NaN or inf for robot\(s\) \[1\]"):
        step(env, td, action)


def test_out_of_range_actions_are_clipped():
    """v < 0 -> 0, v > v_m -> v_m, |w| > w_m -> w_m, d > max_duration -> max_duration, d < 0 -> 0."""
    env = open_env([FAR] * 5)
    td = env.reset()
    raw = actions(
        [-1.0, 0.5, 1.0],  # v -> 0: turns on the spot
        [2.0, 0.0, 1.0],  # v -> 0.6
        [0.2, 5.0, 1.0],  # w -> 0.9
        [0.1, -5.0, 10.0],  # w -> -0.9, d -> 4
        [0.3, 0.0, -2.0],  # d -> 0
    )
    nxt = step(env, td, raw)
    torch.testing.assert_close(
        env.clip_action(raw),
        actions(
            [0.0, 0.5, 1.0], [0.6, 0.0, 1.0], [0.2, 0.9, 1.0], [0.1, -0.9, 4.0], [0.3, 0.0, 0.0]
        ),
    )
    torch.testing.assert_close(nxt[keys.DURATION][:, 0], torch.tensor([1.0, 1.0, 1.0, 4.0, 0.0]))
    pose = nxt[keys.POSE]
    start = torch.tensor(FAR[:3])
    torch.testing.assert_close(pose[0, :2], start[:2])  # did not move
    assert pose[0, 2].item() == pytest.approx(0.5)
    assert pose[1, 0].item() == pytest.approx(5.6, abs=1e-5)  # 0.6 m/s for 1 s
    assert pose[2, 2].item() == pytest.approx(0.9, abs=1e-6)
    assert pose[3, 2].item() == pytest.approx(-3.6 + 2 * math.pi, abs=1e-5)  # -0.9 * 4, wrapped
    torch.testing.assert_close(pose[4], start)
    torch.testing.assert_close(nxt[keys.PATH_LENGTH][:, 0], torch.tensor([0, 0.6, 0.2, 0.4, 0]))


# ---------------------------------------------------------------------------------- arguments


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mode": "mode3"}, "mode"),
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2.0}, "num_envs"),
        ({"control_interval": 0.0}, "control_interval"),
        ({"max_duration": -1.0}, "max_duration"),
        ({"max_decisions": 0}, "max_decisions"),
        ({"scenario": "forest"}, "unknown scenario"),
    ],
)
def test_invalid_constructor_args(kwargs, match):
    with pytest.raises(ValueError, match=match):
        NavigationEnv(**kwargs)


def test_current_episode_before_reset():
    env = NavigationEnv("spiral")
    with pytest.raises(RuntimeError, match="reset"):
        env.current_episode(0)
    env.reset()
    assert env.current_episode(0).index == 0
