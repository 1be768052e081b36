"""Trajectory figures like the paper's Fig. 3: map, path, planning points, start and goal (OpenCV)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from afst_rl.sim.kinematics import arc_xy
from afst_rl.world import GridMap

PATH_COLOR = (0, 200, 255)  # BGR yellow-orange, as the paper's yellow curves
POINT_COLOR = (0, 120, 255)
START_COLOR = (60, 170, 60)
GOAL_COLOR = (200, 80, 30)
COLLISION_COLOR = (40, 40, 220)


def arc_points(poses: np.ndarray, commands: np.ndarray, step: float = 0.02) -> np.ndarray:
    """Densely sampled path [P, 2] [m] of decisions starting at ``poses`` [K, 3] and driving
    ``commands`` [K, 3] = (v, omega, tau executed)."""
    if len(poses) == 0:
        return np.zeros((0, 2))
    pose = torch.as_tensor(poses, dtype=torch.float64)
    v, w, tau = (torch.as_tensor(commands[:, i], dtype=torch.float64) for i in range(3))
    count = max(2, int(np.ceil((commands[:, 0] * commands[:, 2]).max() / step)) + 1)
    t = tau[:, None] * torch.linspace(0, 1, count, dtype=torch.float64)[None, :]
    return arc_xy(pose, v, w, t).reshape(-1, 2).numpy()


def render_trajectory(
    grid_map: GridMap,
    path: np.ndarray,
    planning_points: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    robot_radius: float = 0.17,
    goal_radius: float = 0.3,
    collided: bool = False,
    title: str = "",
    max_side: int = 800,
) -> np.ndarray:
    """BGR image of one episode.

    Args:
        grid_map: the map. path: [P, 2] world points [m]. planning_points: [K, 2] where the
            policy planned (the dots of Fig. 3). start: (x, y, theta). goal: (x, y).
        collided: mark the last pose as a collision. title: text drawn at the top.
        max_side: longest image side [px] (maps are scaled up or down to it).
    """
    h, w = grid_map.shape
    scale = max_side / max(h, w)
    img = np.where(grid_map.occupancy[..., None] > 0, 60, 255).astype(np.uint8).repeat(3, axis=2)
    img = cv2.resize(
        img, (int(round(w * scale)), int(round(h * scale))), interpolation=cv2.INTER_NEAREST
    )
    px_per_m = scale / grid_map.resolution

    def to_px(xy: np.ndarray) -> np.ndarray:
        rc = grid_map.world_to_pixel(np.asarray(xy, dtype=np.float64))
        return np.stack([(rc[..., 1] + 0.5) * scale, (rc[..., 0] + 0.5) * scale], -1)

    def circle(xy, radius_m, color, thickness=-1):
        c = to_px(xy[:2])
        cv2.circle(
            img,
            (int(round(c[0])), int(round(c[1]))),
            max(2, int(round(radius_m * px_per_m))),
            color,
            thickness,
            cv2.LINE_AA,
        )

    circle(goal, goal_radius, GOAL_COLOR, 2)
    circle(goal, 0.05, GOAL_COLOR)
    if len(path) > 1:
        pts = np.round(to_px(path)).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(
            img, [pts], False, PATH_COLOR, max(1, int(round(0.04 * px_per_m))), cv2.LINE_AA
        )
    for p in planning_points:
        circle(p, 0.04, POINT_COLOR)
    circle(start, robot_radius, START_COLOR, 2)
    tip = np.asarray(start[:2]) + robot_radius * np.array([np.cos(start[2]), np.sin(start[2])])
    a, b = to_px(start[:2]), to_px(tip)
    cv2.line(
        img,
        tuple(int(round(x)) for x in a),
        tuple(int(round(x)) for x in b),
        START_COLOR,
        2,
        cv2.LINE_AA,
    )
    if collided and len(path):
        circle(path[-1], robot_radius, COLLISION_COLOR, 2)
    if title:
        cv2.putText(
            img, title, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 1, cv2.LINE_AA
        )
    return img


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an image, creating parent folders; raises if OpenCV cannot write it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write image '{path}'")
    return path


def outcome_text(arrived: bool, collided: bool) -> str:
    """'arrived', 'collision' or 'timeout'."""
    return "arrived" if arrived else ("collision" if collided else "timeout")


def render_episode(
    episode,
    poses: np.ndarray,
    commands: np.ndarray,
    collided: bool,
    title: str,
    robot_radius: float = 0.17,
    goal_radius: float = 0.3,
) -> np.ndarray:
    """Figure of a recorded episode: ``poses`` [K + 1, 3] arc starts and end, ``commands`` [K, 3]
    executed (v, omega, tau); the planning points are the arc starts."""
    return render_trajectory(
        episode.grid_map,
        arc_points(poses[:-1], commands),
        poses[:-1, :2],
        episode.start,
        episode.goal,
        robot_radius,
        goal_radius,
        collided,
        title,
    )
