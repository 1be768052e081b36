"""Scenarios: registry, seeded determinism, valid (clear, reachable) starts/goals, from_map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import afst_rl
from afst_rl.world import (
    PAPER_SCENARIOS,
    SCENARIOS,
    FromMap,
    GridMap,
    MapError,
    Scenario,
    make_scenario,
)

MAPS = Path(afst_rl.__file__).parent / "assets" / "maps"
RADIUS = 0.17


@pytest.fixture(scope="module")
def depot() -> GridMap:
    return GridMap.from_ros_yaml(MAPS / "depot.yaml")


def test_make_scenario_names():
    assert set(PAPER_SCENARIOS) == {"sparse", "dense", "spiral", "zigzag", "hybrid"}
    for name in PAPER_SCENARIOS:
        scenario = make_scenario(name)
        assert isinstance(scenario, SCENARIOS[name])
        assert scenario.name == name
        assert scenario.robot_radius == RADIUS
        ep = scenario.episode(0, 0)
        assert ep.grid_map.shape == scenario.map_shape
    assert make_scenario("spiral").map_shape == (120, 120)  # 6 m at 0.05 m/px
    assert make_scenario("sparse").map_shape == (200, 200)
    instance = make_scenario("dense")
    assert make_scenario(instance) is instance


def test_unknown_scenario_lists_names():
    with pytest.raises(ValueError, match="unknown scenario 'forest'") as info:
        make_scenario("forest")
    for name in (*PAPER_SCENARIOS, "from_map"):
        assert name in str(info.value)


def test_bad_scenario_args():
    with pytest.raises(ValueError, match="robot_radius"):
        make_scenario("sparse", robot_radius=0.0)
    with pytest.raises(ValueError, match="episodes_per_layout"):
        make_scenario("sparse", episodes_per_layout=0)


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_same_seed_same_episode(name):
    a, b = make_scenario(name), make_scenario(name)  # independent caches
    for index in (0, 5, 13):
        ea = a.episode(3, index)
        b.episode(3, index + 1)  # drawing other episodes first must not matter
        eb = b.episode(3, index)
        np.testing.assert_array_equal(ea.grid_map.occupancy, eb.grid_map.occupancy)
        np.testing.assert_array_equal(ea.start, eb.start)
        np.testing.assert_array_equal(ea.goal, eb.goal)
        assert ea.index == eb.index == index


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_different_seed_differs(name):
    scenario = make_scenario(name)
    for index in (0, 1, 7):
        ea, eb = scenario.episode(0, index), scenario.episode(1, index)
        assert not np.array_equal(ea.grid_map.occupancy, eb.grid_map.occupancy)
        assert not np.array_equal(ea.start, eb.start)


def test_episodes_per_layout():
    scenario = make_scenario("sparse", episodes_per_layout=4)
    eps = scenario.episodes(0, 8)
    # layouts 0..3 and 4..7 each share one map (unless a layout was redrawn), start/goal differ
    assert eps[0].grid_map is eps[1].grid_map is eps[3].grid_map
    assert eps[3].grid_map is not eps[4].grid_map
    assert not np.array_equal(eps[0].start, eps[1].start)
    assert [e.index for e in scenario.episodes(0, 3, first=10)] == [10, 11, 12]


def flood_fill(free: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    """Cells 8-connected to ``seed`` through ``free`` cells, by repeated numpy dilation
    (independent of OpenCV's labelling)."""
    reached = np.zeros_like(free)
    reached[seed] = free[seed]
    while True:
        padded = np.pad(reached, 1)
        grown = np.zeros_like(reached)
        for dr in (0, 1, 2):
            for dc in (0, 1, 2):
                grown |= padded[dr : dr + free.shape[0], dc : dc + free.shape[1]]
        grown &= free
        if np.array_equal(grown, reached):
            return reached
        reached = grown


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_first_500_episodes_valid(name):
    scenario = make_scenario(name)
    for ep in scenario.episodes(0, 500):
        grid = ep.grid_map
        start, goal = ep.start[:2], ep.goal
        assert ep.start.shape == (3,) and goal.shape == (2,)
        assert -np.pi <= ep.start[2] <= np.pi
        assert grid.contains(start) and grid.contains(goal)
        assert grid.clearance_at(start) >= RADIUS + scenario.margin - 1e-6
        assert grid.clearance_at(goal) >= RADIUS + scenario.margin - 1e-6
        assert grid.reachable(start, goal, RADIUS)
        if name == "hybrid":
            assert np.hypot(*(goal - start)) >= 3.0 - 1e-9


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_components_match_flood_fill(name):
    """The labels behind GridMap.reachable agree with a hand-written flood fill from the start."""
    ep = make_scenario(name).episode(0, 40)
    grid = ep.grid_map
    a = tuple(np.rint(grid.world_to_pixel(ep.start[:2])).astype(int))
    b = tuple(np.rint(grid.world_to_pixel(ep.goal)).astype(int))
    reached = flood_fill(grid.clearance >= RADIUS, a)
    assert reached[b]
    labels = grid.components(RADIUS)
    np.testing.assert_array_equal(reached, labels == labels[a])


def test_spiral_straight_line_blocked():
    """The goal sits inside the spiral: the straight segment start -> goal hits a wall."""
    scenario = make_scenario("spiral")
    for ep in scenario.episodes(0, 50):
        grid = ep.grid_map
        s = np.linspace(0.0, 1.0, 400)[:, None]
        pts = ep.start[:2] + s * (ep.goal - ep.start[:2])
        rc = np.floor(grid.world_to_pixel(pts) + 0.5).astype(int)
        assert grid.occupancy[rc[:, 0], rc[:, 1]].any()
        assert grid.reachable(ep.start[:2], ep.goal, RADIUS)  # ... yet the goal can be reached
        assert np.all(np.abs(ep.goal - 3.0) <= 0.2 + 1e-9)
        assert abs(ep.start[0] - 5.5) <= 0.2 + 1e-9 and abs(ep.start[1] - 3.0) <= 0.2 + 1e-9


# ---------------------------------------------------------------------------------- from_map


def test_from_map_given_start_goal(depot):
    scenario = FromMap(depot, start=[3.0, 3.0, 0.5], goal=[27.0, 12.0])
    assert scenario.shares_map and scenario.map_shape == depot.shape
    for index in (0, 1, 9):
        ep = scenario.episode(0, index)
        assert ep.grid_map is depot
        np.testing.assert_array_equal(ep.start, [3.0, 3.0, 0.5])
        np.testing.assert_array_equal(ep.goal, [27.0, 12.0])
        assert ep.index == index
    assert isinstance(make_scenario("from_map", grid_map=depot), Scenario)


def test_from_map_start_in_obstacle(depot):
    assert depot.clearance_at(np.array([0.1, 7.0])) < 0  # the west wall
    with pytest.raises(MapError, match="task 0 start .*obstacle"):
        FromMap(depot, start=[0.1, 7.0, 0.0], goal=[27.0, 12.0])


def test_from_map_goal_off_map(depot):
    with pytest.raises(MapError, match="task 0 goal .*off the map"):
        FromMap(depot, start=[3.0, 3.0, 0.0], goal=[40.0, 5.0])


def test_from_map_goal_unreachable(depot):
    # a free pocket enclosed by a shelf: clear of obstacles but not connected to the hall
    pocket = np.array([18.525, 3.175])
    assert depot.clearance_at(pocket) >= RADIUS + 0.05
    with pytest.raises(MapError, match="cannot be reached"):
        FromMap(depot, start=[3.0, 3.0, 0.0], goal=pocket.tolist())


def test_from_map_argument_errors(depot):
    with pytest.raises(ValueError, match="both"):
        FromMap(depot, start=[3.0, 3.0, 0.0])
    with pytest.raises(ValueError, match="start"):
        FromMap(depot, start=[3.0, 3.0], goal=[27.0, 12.0])
    with pytest.raises(ValueError, match="tasks"):
        FromMap(depot, tasks=np.zeros((2, 4)))
    with pytest.raises(TypeError, match="GridMap"):
        FromMap("depot.yaml")


def test_from_map_tasks(depot):
    tasks = np.array([[3.0, 3.0, 0.0, 27.0, 12.0], [27.0, 12.0, 1.0, 3.0, 3.0], [5, 10, -1, 10, 5]])
    scenario = FromMap(depot, tasks=tasks)
    for index in range(7):
        ep = scenario.episode(4, index)
        np.testing.assert_array_equal(ep.start, tasks[index % 3, :3])
        np.testing.assert_array_equal(ep.goal, tasks[index % 3, 3:])
    bad = tasks.copy()
    bad[2, 3:] = [0.1, 7.0]
    with pytest.raises(MapError, match="task 2 goal"):
        FromMap(depot, tasks=bad)


def test_from_map_sampled_episodes(depot):
    scenario = FromMap(depot)
    again = FromMap(depot)
    for index in range(20):
        ep = scenario.episode(0, index)
        np.testing.assert_array_equal(ep.start, again.episode(0, index).start)
        assert depot.clearance_at(ep.start[:2]) >= RADIUS
        assert depot.clearance_at(ep.goal) >= RADIUS
        assert depot.reachable(ep.start[:2], ep.goal, RADIUS)
        assert np.hypot(*(ep.goal - ep.start[:2])) >= 2.0
