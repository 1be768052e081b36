"""Navigation scenarios of the paper (Sec. V-B): sparse, dense, spiral, zigzag, hybrid, and from_map.

A scenario turns ``(seed, index)`` into one :class:`Episode` (map, start pose, goal) exactly, so an
evaluation set of the first 500 episodes is the same on every run and every batch size.
Starts and goals are collision-free and reachable: both lie in one connected component of the
free space inflated by the robot radius plus a margin.
"""

from __future__ import annotations

import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass

import cv2
import numpy as np

from afst_rl.world.grid_map import GridMap, MapError

RESOLUTION = 0.05  # [m/px] of the generated scenario maps
WALL = 0.1  # [m] thickness of generated walls
MAX_LAYOUT_TRIES = 50  # bounded retries when random obstacles disconnect start and goal
LAYOUT_CACHE = 512  # recently drawn layouts kept per scenario instance


@dataclass(frozen=True, eq=False)
class Episode:
    """One navigation task.

    Args:
        grid_map: the world.
        start: float64 [3], (x, y, theta) [m, m, rad].
        goal: float64 [2], (x, y) [m].
        index: position of this episode in the scenario's seeded stream.
    """

    grid_map: GridMap
    start: np.ndarray
    goal: np.ndarray
    index: int = 0


def _rng(name: str, *parts: int) -> np.random.Generator:
    """Generator fixed by a name and non-negative integers (seed, index, ...)."""
    return np.random.default_rng(
        np.random.SeedSequence([zlib.crc32(name.encode()), *(int(p) for p in parts)])
    )


class Scenario(ABC):
    """A family of episodes. Subclasses draw maps and start/goal pairs from a seeded generator.

    Args:
        robot_radius: radius of the robot disc [m]. Defaults to 0.17 (TurtleBot 2).
        margin: extra clearance required around starts and goals [m]. Defaults to 0.05.
    """

    name = "scenario"
    shares_map = False  # True when every episode uses one and the same GridMap

    def __init__(self, robot_radius: float = 0.17, margin: float = 0.05) -> None:
        if robot_radius <= 0:
            raise ValueError(f"robot_radius must be > 0 m, got {robot_radius}")
        self.robot_radius = float(robot_radius)
        self.margin = float(margin)

    @property
    @abstractmethod
    def map_shape(self) -> tuple[int, int]:
        """(H, W) of every map of this scenario."""

    @abstractmethod
    def episode(self, seed: int, index: int) -> Episode:
        """The ``index``-th episode of the stream fixed by ``seed``."""

    def episodes(self, seed: int, count: int, first: int = 0) -> list[Episode]:
        return [self.episode(seed, i) for i in range(first, first + count)]

    # shared helpers --------------------------------------------------------------------------
    @property
    def _clear(self) -> float:
        return self.robot_radius + self.margin


class _DrawnScenario(Scenario):
    """A scenario whose maps are drawn in a square room of ``size`` metres with border walls.

    Args:
        episodes_per_layout: consecutive episodes that share one obstacle layout (each with its
            own start, goal and heading). Drawing a layout costs ~1.5 ms, sampling a start/goal
            pair ~0.2 ms. Defaults to 4.
    """

    size = 10.0  # [m]
    start_region: tuple[float, float, float, float] | None = None  # x0, x1, y0, y1 [m]
    goal_region: tuple[float, float, float, float] | None = None
    random_side = False  # rotate the start/goal regions by k * 90 deg per episode
    min_goal_distance = 3.0  # [m] for free start/goal sampling

    def __init__(
        self, robot_radius: float = 0.17, margin: float = 0.05, episodes_per_layout: int = 4
    ) -> None:
        super().__init__(robot_radius, margin)
        if not (isinstance(episodes_per_layout, int) and episodes_per_layout >= 1):
            raise ValueError(
                f"episodes_per_layout must be a positive integer, got {episodes_per_layout!r}"
            )
        self.episodes_per_layout = episodes_per_layout
        self._layouts: dict[tuple[int, int, int], GridMap] = {}

    @property
    def map_shape(self) -> tuple[int, int]:
        n = int(round(self.size / RESOLUTION))
        return n, n

    def _blank(self) -> np.ndarray:
        h, w = self.map_shape
        img = np.zeros((h, w), np.uint8)
        t = int(round(WALL / RESOLUTION))
        img[:t, :] = img[-t:, :] = img[:, :t] = img[:, -t:] = 1
        return img

    def _px(self, x: float, y: float) -> tuple[int, int]:
        """World (x, y) [m] -> OpenCV point (col, row)."""
        h, _ = self.map_shape
        return int(round(x / RESOLUTION)), int(round(h - y / RESOLUTION))

    def _wall(self, img: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> None:
        """Axis-aligned wall from (x0, y0) to (x1, y1) of thickness WALL [m]."""
        h = WALL / 2
        self._box(img, min(x0, x1) - h, min(y0, y1) - h, max(x0, x1) + h, max(y0, y1) + h)

    def _box(self, img: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> None:
        c0, r0 = self._px(x0, y1)
        c1, r1 = self._px(x1, y0)
        cv2.rectangle(img, (c0, r0), (c1 - 1, r1 - 1), 1, thickness=-1)

    def _random_obstacles(self, img, rng, count, size_range, area) -> None:
        """Draw ``count`` rotated rectangles or discs with sides in ``size_range`` [m] whose
        centres lie in ``area`` = (x0, x1, y0, y1) [m]."""
        for _ in range(count):
            cx = rng.uniform(area[0], area[1])
            cy = rng.uniform(area[2], area[3])
            a, b = rng.uniform(*size_range, size=2)
            if rng.random() < 0.3:
                col, row = self._px(cx, cy)
                cv2.circle(img, (col, row), max(1, int(round(a / 2 / RESOLUTION))), 1, thickness=-1)
            else:
                angle = float(rng.uniform(0, 180))
                box = cv2.boxPoints(
                    (
                        (cx / RESOLUTION, self.map_shape[0] - cy / RESOLUTION),
                        (a / RESOLUTION, b / RESOLUTION),
                        angle,
                    )
                )
                cv2.fillPoly(img, [np.round(box).astype(np.int32)], 1)

    @abstractmethod
    def _draw(self, rng: np.random.Generator) -> np.ndarray:
        """uint8 occupancy image for one episode."""

    def _regions(self, rng: np.random.Generator):
        if self.start_region is None:
            return None, None
        if not self.random_side:
            return self.start_region, self.goal_region
        k = int(rng.integers(4))
        return _rotate_region(self.start_region, k, self.size), _rotate_region(
            self.goal_region, k, self.size
        )

    def layout(self, seed: int, layout_index: int, attempt: int = 0) -> GridMap:
        """The ``layout_index``-th map of the stream fixed by ``seed`` (recent ones cached);
        ``attempt`` > 0 draws a replacement for a layout without a valid start/goal pair."""
        key = (int(seed), int(layout_index), int(attempt))
        grid = self._layouts.get(key)
        if grid is None:
            rng = _rng(self.name + "/layout", *key)
            grid = GridMap(self._draw(rng), RESOLUTION, name=self.name)
            grid.components(self._clear)  # warm the cached fields
            if len(self._layouts) >= LAYOUT_CACHE:
                self._layouts.pop(next(iter(self._layouts)))
            self._layouts[key] = grid
        return grid

    def episode(self, seed: int, index: int) -> Episode:
        """Episode ``index`` uses layout ``index // episodes_per_layout`` (a new layout is drawn
        if that one has no valid start/goal pair) and its own seeded start, goal and heading."""
        rng = _rng(self.name, seed, index)
        base = int(index) // self.episodes_per_layout
        for attempt in range(MAX_LAYOUT_TRIES):
            grid = self.layout(seed, base, attempt)
            start_region, goal_region = self._regions(rng)
            pair = _sample_pair(
                grid, rng, self._clear, start_region, goal_region, self.min_goal_distance
            )
            if pair is not None:
                start_xy, goal = pair
                start = np.array([start_xy[0], start_xy[1], rng.uniform(-np.pi, np.pi)])
                return Episode(grid, start, goal, index)
        raise RuntimeError(
            f"{self.name}: no reachable start/goal after {MAX_LAYOUT_TRIES} layouts (seed {seed}, index {index})"
        )


def _rotate_region(region, k: int, size: float):
    """Rotate an (x0, x1, y0, y1) box by k * 90 degrees about the room centre."""
    x0, x1, y0, y1 = region
    corners = np.array([[x0, y0], [x1, y1]]) - size / 2
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])
    for _ in range(k):
        corners = corners @ rot.T
    corners += size / 2
    return (*sorted(corners[:, 0]), *sorted(corners[:, 1]))


def _cell_centres(grid: GridMap) -> tuple[np.ndarray, np.ndarray]:
    """World x of each column and y of each row of cell centres [m]: ([W], [H])."""
    h, w = grid.shape
    xs = grid.origin[0] + (np.arange(w) + 0.5) * grid.resolution
    ys = grid.origin[1] + (h - 0.5 - np.arange(h)) * grid.resolution
    return xs, ys


def _region_mask(grid: GridMap, region) -> np.ndarray:
    if region is None:
        return np.ones(grid.shape, bool)
    xs, ys = _cell_centres(grid)
    x0, x1, y0, y1 = region
    return ((ys >= y0) & (ys <= y1))[:, None] & ((xs >= x0) & (xs <= x1))[None, :]


def _sample_pair(grid, rng, clearance, start_region, goal_region, min_distance):
    """Sample (start_xy, goal_xy) in one inflated free component, or None if impossible."""
    labels = grid.components(clearance)
    start_cells = np.flatnonzero((labels > 0) & _region_mask(grid, start_region))
    if start_cells.size == 0:
        return None
    goal_ok = (labels > 0) & _region_mask(grid, goal_region)
    for _ in range(20):
        s = int(rng.choice(start_cells))
        same = goal_ok & (labels == labels.flat[s])
        s_xy = grid.pixel_to_world(np.array(np.unravel_index(s, grid.shape), float))
        if goal_region is None:
            xs, ys = _cell_centres(grid)
            same &= np.hypot(xs[None, :] - s_xy[0], ys[:, None] - s_xy[1]) >= min_distance
        goal_cells = np.flatnonzero(same)
        if goal_cells.size:
            g = int(rng.choice(goal_cells))
            g_xy = grid.pixel_to_world(np.array(np.unravel_index(g, grid.shape), float))
            return s_xy, g_xy
    return None


class Sparse(_DrawnScenario):
    """10 x 10 m room with 6 obstacles of random size and place (the training scenario).

    Start and goal are drawn from strips on opposite sides of the room (the side is random), so the
    straight line between them usually crosses the obstacle field.
    """

    name = "sparse"
    size = 10.0
    start_region = (0.4, 1.6, 0.4, 9.6)
    goal_region = (8.4, 9.6, 0.4, 9.6)
    random_side = True
    obstacles = 6
    obstacle_size = (0.5, 2.0)  # [m]

    def _draw(self, rng):
        img = self._blank()
        self._random_obstacles(img, rng, self.obstacles, self.obstacle_size, (1.5, 8.5, 1.0, 9.0))
        return img


class Dense(Sparse):
    """10 x 10 m room with 32 small obstacles; start and goal on opposite sides."""

    name = "dense"
    obstacles = 32
    obstacle_size = (0.2, 0.5)

    def _draw(self, rng):
        img = self._blank()
        self._random_obstacles(img, rng, self.obstacles, self.obstacle_size, (1.2, 8.8, 0.6, 9.4))
        return img


class Spiral(_DrawnScenario):
    """6 x 6 m: a fixed two-ring spiral wall and 5 small random obstacles. The goal is in the inner
    ring, whose opening faces away from the start: the straight line is blocked (a local minimum).
    Start and goal are fixed up to +-0.2 m."""

    name = "spiral"
    size = 6.0
    start_region = (5.3, 5.7, 2.8, 3.2)
    goal_region = (2.8, 3.2, 2.8, 3.2)

    def _draw(self, rng):
        img = self._blank()
        for wall in [
            (1.0, 1.0, 5.0, 1.0),
            (1.0, 1.0, 1.0, 5.0),
            (1.0, 5.0, 5.0, 5.0),  # outer ring, open east
            (2.2, 2.0, 4.0, 2.0),
            (4.0, 2.0, 4.0, 4.0),
            (2.2, 4.0, 4.0, 4.0),  # inner ring, open west
        ]:
            self._wall(img, *wall)
        self._random_obstacles(img, rng, 5, (0.15, 0.25), (0.3, 5.7, 0.3, 5.7))
        return img


class Zigzag(_DrawnScenario):
    """6 x 6 m: three fixed staggered walls and 5 small random obstacles; start and goal fixed
    (+-0.2 m) at the two ends of the zigzag corridor."""

    name = "zigzag"
    size = 6.0
    start_region = (0.55, 0.95, 0.55, 0.95)
    goal_region = (5.05, 5.45, 0.55, 0.95)

    def _draw(self, rng):
        img = self._blank()
        for wall in [(1.5, 0.0, 1.5, 4.6), (3.0, 1.4, 3.0, 6.0), (4.5, 0.0, 4.5, 4.6)]:
            self._wall(img, *wall)
        self._random_obstacles(img, rng, 5, (0.15, 0.25), (0.3, 5.7, 0.3, 5.7))
        return img


class Hybrid(_DrawnScenario):
    """10 x 10 m: zigzag-like staggered walls plus 32 small obstacles; random start and goal at
    least 3 m apart."""

    name = "hybrid"
    size = 10.0

    def _draw(self, rng):
        img = self._blank()
        for wall in [(2.5, 0.0, 2.5, 7.0), (5.0, 3.0, 5.0, 10.0), (7.5, 0.0, 7.5, 7.0)]:
            self._wall(img, *wall)
        self._random_obstacles(img, rng, 32, (0.2, 0.5), (0.5, 9.5, 0.5, 9.5))
        return img


class FromMap(Scenario):
    """Episodes on a user's map.

    Args:
        grid_map: the map.
        start: (x, y, yaw) [m, m, rad], or None to sample. Must be given together with ``goal``.
        goal: (x, y) [m], or None to sample.
        tasks: float [K, 5] rows (x, y, yaw, goal_x, goal_y); episode i runs task i mod K.
        min_goal_distance: minimum start-goal distance when sampling [m]. Defaults to 2.0.
    """

    name = "from_map"
    shares_map = True

    def __init__(
        self,
        grid_map: GridMap,
        start=None,
        goal=None,
        tasks=None,
        min_goal_distance: float = 2.0,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        if not isinstance(grid_map, GridMap):
            raise TypeError(f"from_map needs a GridMap, got {type(grid_map).__name__}")
        self.grid_map = grid_map
        self.min_goal_distance = float(min_goal_distance)
        if (start is None) != (goal is None):
            raise ValueError("from_map: give both start=[x, y, yaw] and goal=[x, y], or neither")
        if tasks is None and start is not None:
            tasks = [[*_as_floats(start, 3, "start"), *_as_floats(goal, 2, "goal")]]
        self.tasks = None
        if tasks is not None:
            tasks = np.asarray(tasks, dtype=np.float64)
            if tasks.ndim != 2 or tasks.shape[1] != 5 or len(tasks) == 0:
                raise ValueError(
                    f"tasks must be rows of (x, y, yaw, goal_x, goal_y), got shape {tasks.shape}"
                )
            for i, t in enumerate(tasks):
                grid_map.check_pose(t[:2], self._clear, what=f"task {i} start")
                grid_map.check_pose(t[3:5], self._clear, what=f"task {i} goal")
                if not grid_map.reachable(t[:2], t[3:5], self._clear):
                    raise MapError(
                        f"task {i}: the goal ({t[3]:.2f}, {t[4]:.2f}) cannot be reached from the start ({t[0]:.2f}, {t[1]:.2f}) by a robot of radius {self.robot_radius} m"
                    )
            self.tasks = tasks

    @property
    def map_shape(self) -> tuple[int, int]:
        return self.grid_map.shape

    def episode(self, seed: int, index: int) -> Episode:
        if self.tasks is not None:
            t = self.tasks[index % len(self.tasks)]
            return Episode(self.grid_map, t[:3].copy(), t[3:5].copy(), index)
        rng = _rng(self.name, seed, index)
        pair = _sample_pair(self.grid_map, rng, self._clear, None, None, self.min_goal_distance)
        if pair is None:
            raise MapError(
                f"map '{self.grid_map.name}' has no two reachable free positions {self.min_goal_distance} m apart for a robot of radius {self.robot_radius} m"
            )
        start_xy, goal = pair
        return Episode(
            self.grid_map, np.array([*start_xy, rng.uniform(-np.pi, np.pi)]), goal, index
        )


def _as_floats(value, n: int, what: str) -> list[float]:
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError) as err:
        raise ValueError(f"{what} must be a list of {n} numbers, got {value!r}") from err
    if len(out) != n or not np.all(np.isfinite(out)):
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return out


SCENARIOS: dict[str, type[Scenario]] = {
    cls.name: cls for cls in (Sparse, Dense, Spiral, Zigzag, Hybrid, FromMap)
}
PAPER_SCENARIOS = ("sparse", "dense", "spiral", "zigzag", "hybrid")


def make_scenario(name: str | Scenario, **kwargs) -> Scenario:
    """Build a scenario by name (``sparse``, ``dense``, ``spiral``, ``zigzag``, ``hybrid``,
    ``from_map``); a Scenario instance passes through."""
    if isinstance(name, Scenario):
        return name
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario '{name}'; choose one of {sorted(SCENARIOS)}")
    return SCENARIOS[name](**kwargs)
