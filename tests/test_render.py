"""Trajectory figures and the afst-render / afst-demo entry points."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

import afst_rl
from afst_rl import cli
from afst_rl.evaluation.render import PATH_COLOR, arc_points, render_trajectory, save_png
from afst_rl.world import PAPER_SCENARIOS, GridMap

MAPS = Path(afst_rl.__file__).parent / "assets" / "maps"


def path_mask(img: np.ndarray) -> np.ndarray:
    return np.all(img == np.array(PATH_COLOR, np.uint8), axis=-1)


@pytest.fixture
def grid() -> GridMap:
    occ = np.zeros((60, 80), np.uint8)  # 4 x 3 m at 0.05 m/px
    occ[:, 40:42] = 1
    return GridMap(occ, 0.05)


def test_render_trajectory_size_and_path(grid):
    path = np.stack([np.linspace(0.5, 1.5, 50), np.full(50, 2.0)], -1)  # y = 2 m, x 0.5 .. 1.5 m
    start, goal = np.array([0.5, 2.0, 0.0]), np.array([3.0, 1.0])
    img = render_trajectory(grid, path, path[::10], start, goal)
    assert img.shape == (600, 800, 3) and img.dtype == np.uint8  # scaled to max_side 800
    mask = path_mask(img)
    assert mask.sum() > 100
    rows, cols = np.nonzero(mask)
    # y = 2 m is 1 m below the top of a 3 m map: row 200 of 600; x 0.5 .. 1.5 m: cols 100 .. 300
    assert np.all(np.abs(rows - 200) <= 5)
    assert cols.min() >= 90 and cols.max() <= 310 and cols.max() - cols.min() > 150
    # obstacles are dark, free space white
    assert np.all(img[300, 405] == 60) and np.all(img[550, 700] == 255)
    # no path, no path colour
    assert not path_mask(render_trajectory(grid, path[:1], path[:0], start, goal)).any()
    small = render_trajectory(grid, path, path, start, goal, max_side=200, title="t")
    assert small.shape == (150, 200, 3)


def test_arc_points_follow_the_arcs():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, np.pi / 2]])
    commands = np.array(
        [[0.5, 0.0, 2.0], [0.5, 0.5, 2 * np.pi]]
    )  # straight 1 m, then a half circle
    pts = arc_points(poses, commands)
    first, second = np.split(pts, 2)
    np.testing.assert_allclose(first[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(first[[0, -1], 0], [0.0, 1.0], atol=1e-12)
    centre = np.array([0.0, 0.0])  # radius v / w = 1 m around (1 - 1, 0)
    np.testing.assert_allclose(np.linalg.norm(second - centre, axis=-1), 1.0, atol=1e-9)
    np.testing.assert_allclose(second[-1], [-1.0, 0.0], atol=1e-9)
    assert arc_points(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0, 2)


def test_save_png(tmp_path, grid):
    img = render_trajectory(grid, np.zeros((0, 2)), np.zeros((0, 2)), [1, 1, 0], [3, 2])
    out = save_png(img, tmp_path / "a" / "b.png")
    np.testing.assert_array_equal(cv2.imread(str(out)), img)


def test_cli_render_ros_map(tmp_path, capsys):
    out = tmp_path / "fig.png"
    argv = ["--map", str(MAPS / "lse_arena.yaml"), "--start", "0.6", "0.6", "0"]
    cli.render([*argv, "--goal", "3.3", "2.3", "--out", str(out)])
    img = cv2.imread(str(out))
    assert img.shape == (600, 800, 3)  # 80 x 60 px map scaled to 800 px
    assert path_mask(img).any()
    assert str(out) in capsys.readouterr().out


def test_cli_render_scenario(tmp_path):
    out = tmp_path / "spiral.png"
    cli.render(["--scenario", "spiral", "--seed", "1", "--out", str(out)])
    assert cv2.imread(str(out)).shape == (800, 800, 3)


def test_cli_demo(tmp_path, capsys):
    # seed 1: in seed 0's first hybrid episode the start faces a wall 0.22 m away, and the
    # scripted greedy policy collides within 5 cm, leaving no path to draw
    cli.demo(["--out", str(tmp_path), "--seed", "1"])
    for name in PAPER_SCENARIOS:
        img = cv2.imread(str(tmp_path / f"{name}.png"))
        assert img is not None and img.shape == (800, 800, 3)
        assert path_mask(img).any()
    assert len(capsys.readouterr().out.strip().splitlines()) == len(PAPER_SCENARIOS)
