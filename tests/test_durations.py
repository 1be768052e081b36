"""Trap/open classification of decision points and the duration figures."""

from __future__ import annotations

import numpy as np

from afst_rl.episodes import EpisodeRecord
from afst_rl.evaluation.durations import (
    line_blocked,
    plot_duration_histogram,
    plot_duration_trajectories,
    split_durations,
)
from afst_rl.world import Episode, GridMap


def _wall_map() -> GridMap:
    occ = np.zeros((100, 100), np.uint8)  # 5 x 5 m at 0.05 m
    occ[40:60, 48:52] = 1  # a 0.2 m wide wall, rows 40-59 = y in [2.0, 3.0] m, x in [2.4, 2.6]
    return GridMap(occ, 0.05)


def test_line_blocked_by_a_wall_and_free_around_it():
    grid = _wall_map()
    goal = np.array([4.0, 2.5])
    xy = np.array([[1.0, 2.5], [1.0, 4.5], [3.0, 2.5], [1.0, 0.4]])
    # through the wall; above it (clearance 1.5 m); behind it; below it (clearance > 1.5 m at x 2.5)
    assert line_blocked(grid, xy, goal, 0.17).tolist() == [True, False, False, False]
    # a path passing 0.1 m below the wall's end is blocked for a 0.17 m robot, free for 0.05 m
    grazing = np.array([[1.0, 1.9]])
    assert line_blocked(grid, grazing, np.array([4.0, 1.9]), 0.17).tolist() == [True]
    assert line_blocked(grid, grazing, np.array([4.0, 1.9]), 0.05).tolist() == [False]


def test_split_durations_and_figures(tmp_path):
    grid = _wall_map()
    episode = Episode(grid, np.array([1.0, 2.5, 0.0]), np.array([4.0, 2.5]))
    poses = np.array([[1.0, 2.5, 0.0], [1.0, 4.5, 0.0], [3.0, 2.5, 0.0], [3.5, 2.5, 0.0]])
    commands = np.array([[0.6, 0.0, 0.1], [0.6, 0.0, 2.0], [0.6, 0.0, 0.8]])
    record = EpisodeRecord(
        index=0,
        arrived=True,
        collided=False,
        timeout=False,
        sim_time=2.9,
        path_length=1.7,
        decisions=3,
        planning_time=0.0,
        poses=poses,
        commands=commands,
    )
    split = split_durations([episode], [record])
    assert split["trap"].tolist() == [0.1]
    assert split["open"].tolist() == [2.0, 0.8]
    assert plot_duration_histogram(split, tmp_path / "h.png", "test").stat().st_size > 0
    panels = [{"episode": episode, "record": record, "title": "wall"}]
    assert plot_duration_trajectories(panels, tmp_path / "t.png").stat().st_size > 0
