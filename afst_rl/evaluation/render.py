"""Trajectory figures like the paper's Fig. 3: map, path, planning points, start and goal (OpenCV).

With moving people (an env's ``crowd``), each person's path over the episode is a thin line in
its own colour that fades in from pale (the episode's start, a small ring) to full colour (the
end), with a translucent disc of its radius where it was when the episode ended: at the
collision, for an episode that ended in one. The person who hit the robot has a red ring.
"""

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
# BGR, one per person (cycled): Tableau / ColorBrewer hues apart from the robot's yellow-orange,
# the start's green, the goal's blue and the collision's red
PEOPLE_COLORS = (
    (189, 103, 148),  # purple
    (207, 190, 23),  # cyan
    (75, 86, 140),  # brown
    (194, 119, 227),  # pink
    (34, 189, 188),  # olive
    (119, 158, 27),  # teal
    (110, 90, 60),  # slate
    (138, 41, 231),  # magenta
)
PERSON_FADE = 0.25  # a person's line starts at this fraction of its colour over white


def person_color(j: int) -> tuple[int, int, int]:
    """BGR colour of person ``j`` of a crowd."""
    return PEOPLE_COLORS[j % len(PEOPLE_COLORS)]


def faded(color: tuple[int, int, int], f: float) -> tuple[int, int, int]:
    """``color`` at the fraction ``f`` in [0, 1] of the episode: PERSON_FADE of it over white at
    its start, all of it at its end."""
    a = PERSON_FADE + (1.0 - PERSON_FADE) * f
    return tuple(int(round(255 - a * (255 - c))) for c in color)


def hitter(people: np.ndarray, robot_xy: np.ndarray, robot_radius: float) -> int:
    """Index of the person of ``people`` [P, 3] (x, y, radius) nearest to contact with a robot
    at ``robot_xy`` (the one it collided with, when it collided with a person)."""
    gap = np.linalg.norm(people[:, :2] - np.asarray(robot_xy)[:2], axis=-1) - people[:, 2]
    return int(np.argmin(gap - robot_radius))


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
    crowd: np.ndarray | None = None,
    people_hit: bool = False,
) -> np.ndarray:
    """BGR image of one episode.

    Args:
        grid_map: the map. path: [P, 2] world points [m]. planning_points: [K, 2] where the
            policy planned (the dots of Fig. 3). start: (x, y, theta). goal: (x, y).
        collided: mark the last pose as a collision. title: text drawn at the top.
        max_side: longest image side [px] (maps are scaled up or down to it).
        crowd: [T, Q, 3] (x, y, radius) [m] of Q people at T moments in order, the last at the
            episode's end (see the module docstring), or None. Defaults to None.
        people_hit: the collision was with a person: the one nearest the robot's last
            position gets a red ring. Defaults to False.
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

    def line(a, b, color, thickness):
        a, b = to_px(a), to_px(b)
        cv2.line(
            img,
            tuple(int(round(x)) for x in a),
            tuple(int(round(x)) for x in b),
            color,
            thickness,
            cv2.LINE_AA,
        )

    people = None if crowd is None or not np.size(crowd) else np.asarray(crowd, np.float64)
    circle(goal, goal_radius, GOAL_COLOR, 2)
    circle(goal, 0.05, GOAL_COLOR)
    if people is not None:  # each person's line, pale at the start, full at the end
        thin = max(1, int(round(0.02 * px_per_m)))
        steps = max(len(people) - 1, 1)
        for j in range(people.shape[1]):
            circle(people[0, j], 0.06, faded(person_color(j), 0.0), 1)
            pts = np.round(to_px(people[:, j, :2]) * 16).astype(np.int32)  # 4 fraction bits
            for t in range(len(people) - 1):
                color = faded(person_color(j), (t + 1) / steps)
                a, b = tuple(pts[t].tolist()), tuple(pts[t + 1].tolist())
                cv2.line(img, a, b, color, thin, cv2.LINE_AA, shift=4)
    if len(path) > 1:
        pts = np.round(to_px(path)).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(
            img, [pts], False, PATH_COLOR, max(1, int(round(0.04 * px_per_m))), cv2.LINE_AA
        )
    for p in planning_points:
        circle(p, 0.04, POINT_COLOR)
    if people is not None:  # where each person was at the end: a translucent disc
        end = people[-1]
        overlay = img.copy()
        for j, person in enumerate(end):
            circle(person, person[2], person_color(j))
        cv2.addWeighted(overlay, 0.5, img, 0.5, 0.0, dst=img)
        for j, person in enumerate(end):
            circle(person, person[2], person_color(j), 1)
        if collided and people_hit and len(path) and len(end):
            who = end[hitter(end, path[-1], robot_radius)]
            circle(who, who[2], COLLISION_COLOR, 2)
    circle(start, robot_radius, START_COLOR, 2)
    tip = np.asarray(start[:2]) + robot_radius * np.array([np.cos(start[2]), np.sin(start[2])])
    line(start[:2], tip, START_COLOR, 2)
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


def render_episode(
    episode,
    poses: np.ndarray,
    commands: np.ndarray,
    collided: bool,
    title: str,
    robot_radius: float = 0.17,
    goal_radius: float = 0.3,
    crowd: np.ndarray | None = None,
    people_hit: bool = False,
) -> np.ndarray:
    """Figure of a recorded episode: ``poses`` [K + 1, 3] arc starts and end, ``commands`` [K, 3]
    executed (v, omega, tau); the planning points are the arc starts. ``crowd`` [D + 1, Q, 3]
    and ``people_hit``: the people, as :func:`render_trajectory` draws them."""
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
        crowd=crowd,
        people_hit=people_hit,
    )
