"""Navigation scenarios of the paper (Sec. V-B): sparse, dense, spiral, zigzag, hybrid, and from_map.

A scenario turns ``(seed, index)`` into one :class:`Episode` (map, start pose, goal) exactly, so an
evaluation set of the first 500 episodes is the same on every run and every batch size.
Starts and goals are collision-free and reachable: both lie in one connected component of the
free space inflated by the robot radius plus a margin.

Geometry (paper Sec. V-B and its appendix Table F). Each scenario is sized so that the mean
shortest collision-free path over the 500 test episodes (seed 100000; 8-connected, on the grid
inflated by the 0.17 m robot radius) lies in [0.75, 1.0] x min(AFST, GO-DWA) of Table F:
``afst-scenarios`` prints these figures and draws a preview.

- sparse (the training scenario): 10 x 10 m room, a fixed 1.5 x 3.5 m rectangle in the middle
  (the paper's commented-out footnote: "the position of the large rectangle in the middle is
  fixed ... making sure that there are obstacles between the starting and the target position")
  and 5 random obstacles of 0.5-2 m; start and goal on opposite sides of the rectangle.
- dense: 10 x 10 m, 32 random obstacles of 0.2-0.5 m, start and goal anywhere 2.5-4.5 m apart
  (the paper's dense tasks are short: ~4.4 m).
- spiral: 6 x 6 m, a square spiral wall of 1.5 turns with 0.75 m corridors (0.625 m gaps to the
  room's border on two sides), goal at its centre, start fixed (+-0.2 m) outside it below; the
  straight line always crosses the spiral.
- zigzag: 6 x 6 m switchback of two staggered walls (three 1.67 m wide legs), start and goal
  fixed (+-0.2 m) at the two ends; the straight line always crosses a wall.
- hybrid: 10 x 10 m, three staggered walls (a zigzag of four legs) and 32 small obstacles, start
  and goal at least 3 m apart on the two sides of the middle wall.

Walls, room borders included, are ``WALL`` = 0.25 m thick: two cells of the 0.125 m local map
and five of the 0.05 m scenario grid. The earlier 0.1 m walls were thinner than one local-map
cell, and a wall seen end-on could fall between the laser's beams (2 deg apart: 10 cm at 3 m),
where a probe policy kept clipping wall ends; a 0.25 m end is hit by two or more beams out to
the laser's range. Thicker walls, like the authors' 0.5 m corridor walls, would not leave 0.75 m
corridors (0.41 m to spare around the 0.34 m robot) in a 6 x 6 m spiral of 1.5 turns.

Cost: the ``episodes_per_layout`` (8) consecutive episodes of one layout are drawn together, as
a block fixed by (seed, block index): the layout (draw, exact distance field, components: 0.3-0.6
ms, most of it OpenCV's distance transform), then all their starts and goals at once by
vectorised rejection sampling (~0.05 ms). (scenario, seed, index) still fixes an episode exactly.
Eight episodes per layout (four before) halve the layout's share of a reset; each has its own
start, goal and heading, and the 500 test episodes still cover 63 layouts per scenario.
"""

from __future__ import annotations

import math
import zlib
from abc import ABC, abstractmethod
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import cv2
import numpy as np

from afst_rl.world.grid_map import GridMap, MapError

RESOLUTION = 0.05  # [m/px] of the generated scenario maps
WALL = 0.25  # [m] thickness of generated walls, room borders included (see the module docstring)
MAX_LAYOUT_TRIES = 50  # bounded retries when random obstacles disconnect start and goal
MAX_START_TRIES = 20  # starts tried by exhaustive search before drawing a replacement layout
REJECTION_DRAWS = 32  # candidate cells drawn at once per start or goal ...
REJECTION_ROUNDS = 4  # ... in this many rounds, before the exhaustive search
BLOCK_CACHE = 64  # recently drawn blocks (one layout and its episodes) kept per scenario

Region = tuple[float, float, float, float]  # (x0, x1, y0, y1) [m]
Segment = tuple[float, float, float, float]  # (x0, y0, x1, y1) [m]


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


class _Layout:
    """A map with what start/goal sampling needs (the components of its inflated free space),
    computed once per map.

    Args:
        grid: the map. clearance: required clearance of starts and goals [m].
    """

    def __init__(self, grid: GridMap, clearance: float) -> None:
        self.grid = grid
        self.labels = grid.components(clearance).ravel()  # [H*W], 0 = too close to obstacles
        self._frame = (grid.shape, grid.resolution, grid.origin)
        self.xs, self.ys = _cell_centres(*self._frame)
        self._cells: dict[Region | None, np.ndarray] = {}

    def _box(self, region: Region | None) -> tuple[int, int, int, int]:
        """(r0, r1, c0, c1): the rows and columns of the cells whose centres lie in ``region``."""
        return _region_box(*self._frame, region)

    def _draw_cells(self, rng: np.random.Generator, boxes: np.ndarray) -> np.ndarray:
        """Flat indices [P, REJECTION_DRAWS] of cells drawn uniformly from the cells of each row's
        box (r0, r1, c0, c1) of ``boxes`` [P, 4]."""
        r0, r1, c0, c1 = (b[:, None] for b in boxes.T)
        width = np.maximum(c1 - c0, 1)
        k = rng.integers(np.maximum((r1 - r0) * width, 1), size=(len(boxes), REJECTION_DRAWS))
        return (r0 + k // width) * self.xs.size + c0 + k % width

    def _xy(self, flat: np.ndarray) -> np.ndarray:
        """World (x, y) [m] of the centres of flat cell indices [...] -> [..., 2]."""
        w = self.xs.size
        return np.stack([self.xs[flat % w], self.ys[flat // w]], axis=-1)

    def sample_pairs(
        self,
        rng: np.random.Generator,
        count: int,
        start_region: Region | None,
        goal_region: Region | None,
        goal_distance: tuple[float, float] = (0.0, math.inf),
        swap: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``count`` (start_xy, goal_xy) pairs in one component, ``goal_distance`` = (min, max)
        apart [m], the two regions swapped in the rows where ``swap`` (bool [count]) is set:
        (found bool [count], start_xy [count, 2], goal_xy [count, 2]).

        Each start is uniform over the valid cells of its region and each goal uniform over the
        valid cells of its region that the start can reach: by rejection, all pairs at once
        (``REJECTION_DRAWS`` candidates per round), with an exhaustive search for the rare pair
        that rejection does not find. A start whose goal is not among its round's candidates is
        drawn again: a start with a quarter of the goal cells valid (dense, near a corner) is
        redrawn with probability 0.75^32 = 1e-4, a negligible bias.
        """
        swap = np.zeros(count, bool) if swap is None else np.asarray(swap, bool)
        regions = np.array([self._box(start_region), self._box(goal_region)])  # [2, 4]
        start_boxes, goal_boxes = regions[swap.astype(int)], regions[1 - swap.astype(int)]
        lo, hi = goal_distance
        found = np.zeros(count, bool)
        start, goal = np.zeros((count, 2)), np.zeros((count, 2))
        pending = np.flatnonzero((start_boxes[:, 1] > 0) & (goal_boxes[:, 1] > 0))
        for _ in range(REJECTION_ROUNDS):
            if pending.size == 0:
                break
            rows = np.arange(pending.size)
            s = self._draw_cells(rng, start_boxes[pending])
            s = s[rows, (self.labels[s] > 0).argmax(1)]  # first valid candidate (any if none)
            g = self._draw_cells(rng, goal_boxes[pending])
            ok = (self.labels[g] == self.labels[s][:, None]) & (self.labels[s] > 0)[:, None]
            if lo > 0 or hi < math.inf:
                d2 = ((self._xy(g) - self._xy(s)[:, None]) ** 2).sum(-1)
                ok &= (d2 >= lo * lo) & (d2 <= hi * hi)
            g = g[rows, ok.argmax(1)]
            hit = ok.any(1)
            done = pending[hit]
            found[done] = True
            start[done], goal[done] = self._xy(s[hit]), self._xy(g[hit])
            pending = pending[~hit]
        for i in pending:
            ends = (goal_region, start_region) if swap[i] else (start_region, goal_region)
            pair = self._search_pair(rng, *ends, goal_distance)
            if pair is not None:
                found[i] = True
                start[i], goal[i] = pair
        return found, start, goal

    def _cells_in(self, region: Region | None) -> np.ndarray:
        """Flat indices of the valid cells in ``region``, in increasing order (cached)."""
        if region not in self._cells:
            r0, r1, c0, c1 = self._box(region)
            h, w = self.ys.size, self.xs.size
            valid = np.zeros((h, w), bool)
            valid[r0:r1, c0:c1] = self.labels.reshape(h, w)[r0:r1, c0:c1] > 0
            self._cells[region] = np.flatnonzero(valid)
        return self._cells[region]

    def _search_pair(self, rng, start_region, goal_region, goal_distance):
        """One pair by exhaustive search over the valid cells (``MAX_START_TRIES`` starts), or
        None when those starts reach no goal."""
        starts, goals = self._cells_in(start_region), self._cells_in(goal_region)
        if starts.size == 0 or goals.size == 0:
            return None
        goal_labels, goal_xy = self.labels[goals], self._xy(goals)
        lo, hi = goal_distance
        for _ in range(MAX_START_TRIES):
            s = int(starts[rng.integers(starts.size)])
            ok = goal_labels == self.labels[s]
            if lo > 0 or hi < math.inf:
                d2 = ((goal_xy - self._xy(s)) ** 2).sum(-1)
                ok &= (d2 >= lo * lo) & (d2 <= hi * hi)
            candidates = np.flatnonzero(ok)
            if candidates.size:
                return self._xy(s), goal_xy[candidates[rng.integers(candidates.size)]]
        return None


@lru_cache(maxsize=16)
def _cell_centres(shape, resolution, origin) -> tuple[np.ndarray, np.ndarray]:
    """World x of each column and y of each row of cell centres [m] of a map of ``shape`` (H, W):
    ([W], [H]), read-only (shared by every map of that frame)."""
    h, w = shape
    xs = origin[0] + (np.arange(w) + 0.5) * resolution
    ys = origin[1] + (h - 0.5 - np.arange(h)) * resolution
    xs.flags.writeable = ys.flags.writeable = False
    return xs, ys


@lru_cache(maxsize=64)
def _region_box(shape, resolution, origin, region: Region | None) -> tuple[int, int, int, int]:
    """(r0, r1, c0, c1): the rows and columns of the cells whose centres lie in ``region``
    (all cells if None; (0, 0, 0, 0) if none)."""
    h, w = shape
    if region is None:
        return 0, h, 0, w
    xs, ys = _cell_centres(shape, resolution, origin)
    x0, x1, y0, y1 = region
    cols = np.flatnonzero((xs >= x0) & (xs <= x1))
    rows = np.flatnonzero((ys >= y0) & (ys <= y1))
    if not (cols.size and rows.size):
        return 0, 0, 0, 0
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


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

    @property
    def _clear(self) -> float:
        return self.robot_radius + self.margin


class _DrawnScenario(Scenario):
    """A square room of ``size`` metres with border walls, fixed walls and boxes, and random
    obstacles; subclasses set the geometry as class attributes.

    Args:
        episodes_per_layout: consecutive episodes that share one obstacle layout (each with its
            own start, goal and heading), drawn together as one block. A layout costs 0.3-0.6
            ms, a start/goal pair ~0.01 ms. Defaults to 8; 1 draws a layout per episode.
    """

    size = 10.0  # [m]
    walls: tuple[Segment, ...] = ()  # fixed axis-aligned wall centrelines, WALL thick
    boxes: tuple[Segment, ...] = ()  # fixed filled rectangles (x0, y0, x1, y1) [m]
    obstacles = 0  # random obstacles per layout
    obstacle_size = (0.15, 0.25)  # [m] range of their sides (rectangles) or diameters (discs)
    obstacle_area: Region = (0.3, 9.7, 0.3, 9.7)  # where their centres lie
    start_region: Region | None = None  # None: anywhere
    goal_region: Region | None = None
    swap_ends = False  # start and goal regions swap in a random half of the episodes
    goal_distance = (0.0, math.inf)  # [m] (min, max) straight-line start-goal distance

    def __init__(
        self, robot_radius: float = 0.17, margin: float = 0.05, episodes_per_layout: int = 8
    ) -> None:
        super().__init__(robot_radius, margin)
        if not (isinstance(episodes_per_layout, int) and episodes_per_layout >= 1):
            raise ValueError(
                f"episodes_per_layout must be a positive integer, got {episodes_per_layout!r}"
            )
        self.episodes_per_layout = episodes_per_layout
        # (seed, block) -> its episodes, oldest first; popitem(last=False) evicts atomically
        self._blocks: OrderedDict[tuple[int, int], list[Episode]] = OrderedDict()

    @property
    def map_shape(self) -> tuple[int, int]:
        n = int(round(self.size / RESOLUTION))
        return n, n

    # drawing ---------------------------------------------------------------------------------
    def _px(self, x: float, y: float) -> tuple[int, int]:
        """World (x, y) [m] -> OpenCV point (col, row), the nearest cell corner (halves round
        up, so every wall is exactly round(WALL / RESOLUTION) cells thick)."""
        h, _ = self.map_shape
        return math.floor(x / RESOLUTION + 0.5), math.floor(h - y / RESOLUTION + 0.5)

    def _box(self, img: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> None:
        c0, r0 = self._px(x0, y1)
        c1, r1 = self._px(x1, y0)
        cv2.rectangle(img, (c0, r0), (c1 - 1, r1 - 1), 1, thickness=-1)

    @cached_property
    def fixed_occupancy(self) -> np.ndarray:
        """uint8 [H, W] of the border, the fixed walls and the fixed boxes (read-only)."""
        img = np.zeros(self.map_shape, np.uint8)
        t = int(round(WALL / RESOLUTION))
        img[:t, :] = img[-t:, :] = img[:, :t] = img[:, -t:] = 1
        self._draw_walls(img, self.walls)
        for box in self.boxes:
            self._box(img, *box)
        img.flags.writeable = False
        return img

    def _draw_walls(self, img: np.ndarray, walls) -> None:
        """Draw WALL-thick walls along axis-parallel centreline segments (x0, y0, x1, y1) [m],
        each extended by half a wall at both ends."""
        h = WALL / 2
        for x0, y0, x1, y1 in walls:
            self._box(img, min(x0, x1) - h, min(y0, y1) - h, max(x0, x1) + h, max(y0, y1) + h)

    def _random_obstacles(self, img: np.ndarray, rng: np.random.Generator) -> None:
        """Draw ``obstacles`` rotated rectangles (70 %) or discs with sides in ``obstacle_size``
        [m] whose centres lie in ``obstacle_area``."""
        x0, x1, y0, y1 = self.obstacle_area
        n, h = self.obstacles, self.map_shape[0]
        cx, cy = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)
        sides = rng.uniform(*self.obstacle_size, size=(n, 2)) / RESOLUTION  # [px]
        disc = rng.random(n) < 0.3
        angle = rng.uniform(0, 180, n)  # [deg]
        for i in range(n):
            if disc[i]:
                radius = max(1, int(round(sides[i, 0] / 2)))
                cv2.circle(img, self._px(cx[i], cy[i]), radius, 1, thickness=-1)
            else:
                centre = (cx[i] / RESOLUTION, h - cy[i] / RESOLUTION)
                box = cv2.boxPoints((centre, tuple(sides[i]), float(angle[i])))
                cv2.fillPoly(img, [np.round(box).astype(np.int32)], 1)

    def _draw(self, rng: np.random.Generator) -> np.ndarray:
        """uint8 occupancy image of one layout."""
        img = self.fixed_occupancy.copy()
        self._random_obstacles(img, rng)
        return img

    # episodes --------------------------------------------------------------------------------
    def _layout(self, seed: int, layout_index: int, attempt: int) -> _Layout:
        rng = _rng(self.name + "/layout", seed, layout_index, attempt)
        return _Layout(GridMap(self._draw(rng), RESOLUTION, name=self.name), self._clear)

    def layout(self, seed: int, layout_index: int, attempt: int = 0) -> GridMap:
        """The ``layout_index``-th map of the stream fixed by ``seed`` (drawn afresh);
        ``attempt`` > 0 draws a replacement for a layout without a valid start/goal pair."""
        return self._layout(seed, layout_index, attempt).grid

    def episode(self, seed: int, index: int) -> Episode:
        """Episode ``index`` is one of the block of ``episodes_per_layout`` consecutive episodes
        drawn together on layout ``index // episodes_per_layout`` (see ``_draw_block``)."""
        block, offset = divmod(int(index), self.episodes_per_layout)
        key = (int(seed), block)
        episodes = self._blocks.get(key)
        if episodes is None:
            episodes = self._draw_block(*key)
            if len(self._blocks) >= BLOCK_CACHE:
                self._blocks.popitem(last=False)
            self._blocks[key] = episodes
        return episodes[offset]

    def _draw_block(self, seed: int, block: int) -> list[Episode]:
        """The episodes of one layout, fixed by (seed, block): which end each starts from, its
        start and goal (drawn for all of them at once), its heading. An episode without a valid
        pair on the layout moves to a replacement layout (attempt 1, 2, ...)."""
        count = self.episodes_per_layout
        rng = _rng(self.name, seed, block)
        swap = rng.random(count) < 0.5 if self.swap_ends else np.zeros(count, bool)
        start, goal = np.zeros((count, 3)), np.zeros((count, 2))
        grids: list[GridMap | None] = [None] * count
        pending = np.arange(count)
        for attempt in range(MAX_LAYOUT_TRIES):
            layout = self._layout(seed, block, attempt)
            found, s, g = layout.sample_pairs(
                rng,
                pending.size,
                self.start_region,
                self.goal_region,
                self.goal_distance,
                swap[pending],
            )
            start[pending[found], :2], goal[pending[found]] = s[found], g[found]
            for i in pending[found]:
                grids[i] = layout.grid
            pending = pending[~found]
            if pending.size == 0:
                break
        else:
            raise RuntimeError(
                f"{self.name}: no reachable start/goal after {MAX_LAYOUT_TRIES} layouts (seed {seed}, layout {block})"
            )
        start[:, 2] = rng.uniform(-np.pi, np.pi, size=count)
        first = block * count
        return [Episode(grids[i], start[i].copy(), goal[i].copy(), first + i) for i in range(count)]


def _square_spiral(centre: tuple[float, float], pitch: float, first: int, last: int):
    """Centrelines of a square spiral wall [m]: vertex k of the spiral through the centre is
    reached by arms of 1, 1, 2, 2, 3, 3, ... pitches heading east, north, west, south, ...;
    the wall runs from vertex ``first`` to vertex ``last``, so consecutive parallel arms are
    one ``pitch`` apart and every four arms make one turn."""
    heading = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    x, y = 0, 0
    vertices = [(0, 0)]
    for k in range(last):
        dx, dy = heading[k % 4]
        length = k // 2 + 1
        x, y = x + dx * length, y + dy * length
        vertices.append((x, y))
    cx, cy = centre
    pts = [(cx + pitch * vx, cy + pitch * vy) for vx, vy in vertices[first : last + 1]]
    return tuple((*a, *b) for a, b in zip(pts[:-1], pts[1:], strict=True))


class Sparse(_DrawnScenario):
    """10 x 10 m room: a fixed 1.5 x 3.5 m rectangle in the middle and 5 random obstacles of
    0.5-2 m (the training scenario). Start and goal lie in strips on opposite sides of the
    rectangle (which side is random), so the straight line between them is usually blocked by
    it: the local-minimum traps the paper trains on."""

    name = "sparse"
    size = 10.0
    boxes = ((4.25, 3.25, 5.75, 6.75),)
    obstacles = 5
    obstacle_size = (0.5, 2.0)
    obstacle_area = (0.5, 9.5, 0.5, 9.5)
    start_region = (1.25, 2.75, 2.0, 8.0)
    goal_region = (7.25, 8.75, 2.0, 8.0)
    swap_ends = True


class Dense(_DrawnScenario):
    """10 x 10 m room with 32 small random obstacles; start anywhere and the goal 2.5-4.5 m
    away (the paper's dense tasks are short)."""

    name = "dense"
    size = 10.0
    obstacles = 32
    obstacle_size = (0.2, 0.5)
    obstacle_area = (0.5, 9.5, 0.5, 9.5)
    goal_distance = (2.5, 4.5)


class Spiral(_DrawnScenario):
    """6 x 6 m: a fixed square spiral wall of 1.5 turns (pitch 1 m, corridors 0.75 m) and 5
    small random obstacles. The goal is at the spiral's centre, the start outside below it,
    both fixed up to +-0.2 m: the straight line crosses the spiral (a local minimum), and the
    way in winds about one turn around the goal."""

    name = "spiral"
    size = 6.0
    walls = _square_spiral((3.0, 2.75), 1.0, first=1, last=7)
    obstacles = 5
    obstacle_area = (0.3, 5.7, 0.3, 5.7)
    start_region = (3.8, 4.2, 0.7, 1.1)
    goal_region = (2.8, 3.2, 2.55, 2.95)


class Zigzag(_DrawnScenario):
    """6 x 6 m switchback: two staggered walls make three 1.67 m wide legs; 5 small random
    obstacles. Start and goal are fixed (+-0.2 m) at the two ends, bottom left and top right."""

    name = "zigzag"
    size = 6.0
    walls = ((2.042, 0.0, 2.042, 4.1), (3.958, 1.9, 3.958, 6.0))
    obstacles = 5
    obstacle_area = (0.3, 5.7, 0.3, 5.7)
    start_region = (0.8, 1.2, 0.8, 1.2)
    goal_region = (4.8, 5.2, 4.8, 5.2)


class Hybrid(Dense):
    """Dense plus zigzag walls: three staggered walls (a zigzag of four legs, 3.5 m gaps at their
    ends) and the 32 small random obstacles of dense; start and goal at least 3 m apart, on the
    two sides of the middle wall (which side is random)."""

    name = "hybrid"
    walls = ((2.5, 0.0, 2.5, 6.5), (5.0, 3.5, 5.0, 10.0), (7.5, 0.0, 7.5, 6.5))
    start_region = (0.4, 4.8, 0.4, 9.6)
    goal_region = (5.2, 9.6, 0.4, 9.6)
    swap_ends = True
    goal_distance = (3.0, math.inf)


class Enclosure(_DrawnScenario):
    """10 x 10 m room with a dead end to leave the long way round: the goal lies inside a
    walled 3 x 3 m box with one 1 m door, which faces away from the start in 40 % of the layouts,
    up or down in 25 % each and towards it in 10 %; 4 random obstacles of 0.3-1 m. The start is
    in a strip on the left. Not one of the paper's scenarios: a training scenario for the
    escape experiments (the robot must drive along the box with the goal behind its wall, as in
    the spiral, which it never sees)."""

    name = "enclosure"
    size = 10.0
    obstacles = 4
    obstacle_size = (0.3, 1.0)
    obstacle_area = (0.5, 9.5, 0.5, 9.5)
    start_region = (0.5, 2.5, 1.0, 9.0)
    goal_region = (5.0, 6.0, 4.5, 5.5)
    rings = ((4.0, 3.5, 7.0, 6.5),)  # (x0, y0, x1, y1) [m] of each box's wall centrelines
    door = 1.0  # [m] width of each box's opening
    door_sides = ("right", "top", "bottom", "left")
    door_odds = (0.4, 0.25, 0.25, 0.1)

    def _draw(self, rng: np.random.Generator) -> np.ndarray:
        img = self.fixed_occupancy.copy()
        for ring in self.rings:
            self._draw_ring(img, ring, rng)
        self._random_obstacles(img, rng)
        return img

    def _draw_ring(self, img: np.ndarray, ring, rng: np.random.Generator) -> None:
        """One box of walls with a ``door`` gap at a random place of a random side."""
        x0, y0, x1, y1 = ring
        h = WALL / 2
        side = self.door_sides[rng.choice(len(self.door_sides), p=self.door_odds)]
        corners = {"left": (x0, y0, x0, y1), "right": (x1, y0, x1, y1)}
        corners |= {"bottom": (x0, y0, x1, y0), "top": (x0, y1, x1, y1)}
        walls = [c for name, c in corners.items() if name != side]
        ax, ay, bx, by = corners[side]
        vertical = ax == bx
        a, b = (ay, by) if vertical else (ax, bx)
        # the door: a gap of ``door`` metres between the wall surfaces, clear of the corners
        lo = rng.uniform(a + h + 0.2, b - h - 0.2 - self.door)
        for s0, s1 in ((a, lo - h), (lo + self.door + h, b)):
            walls.append((ax, s0, ax, s1) if vertical else (s0, ay, s1, ay))
        self._draw_walls(img, walls)


class Nested(Enclosure):
    """Enclosure inside a second box 1 m further out (a 0.75 m corridor between the two, as wide
    as the spiral's), each with its own door on a random side: the goal is two dead ends deep.
    Door odds are uniform over the sides. Not one of the paper's scenarios (escape experiments)."""

    name = "nested"
    start_region = (0.5, 2.0, 1.0, 9.0)
    rings = ((4.0, 3.5, 7.0, 6.5), (3.0, 2.5, 8.0, 7.5))
    door_odds = (0.25, 0.25, 0.25, 0.25)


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
    ARRIVAL_RADIUS = 0.3  # [m] the env's goal_radius: a task must start farther from its goal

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
        if tasks is not None and start is not None:
            raise ValueError(
                "from_map: give either tasks= (a file of start/goal rows) or start= and goal= "
                "(one task), not both"
            )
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
                gap = float(np.hypot(t[3] - t[0], t[4] - t[1]))
                if gap <= self.ARRIVAL_RADIUS:
                    raise ValueError(
                        f"task {i} (row {i + 1}): the start ({t[0]:.2f}, {t[1]:.2f}) is {gap:.2f} m from the "
                        f"goal ({t[3]:.2f}, {t[4]:.2f}), within the {self.ARRIVAL_RADIUS} m "
                        "arrival radius, so the episode would score a success after one "
                        "decision; move the start or the goal"
                    )
                if not grid_map.reachable(t[:2], t[3:5], self._clear):
                    raise MapError(
                        f"task {i}: the goal ({t[3]:.2f}, {t[4]:.2f}) cannot be reached from the start ({t[0]:.2f}, {t[1]:.2f}) by a robot of radius {self.robot_radius} m"
                    )
            self.tasks = tasks

    @property
    def map_shape(self) -> tuple[int, int]:
        return self.grid_map.shape

    @cached_property
    def _layout(self) -> _Layout:
        return _Layout(self.grid_map, self._clear)

    def episode(self, seed: int, index: int) -> Episode:
        if self.tasks is not None:
            t = self.tasks[index % len(self.tasks)]
            return Episode(self.grid_map, t[:3].copy(), t[3:5].copy(), index)
        rng = _rng(self.name, seed, index)
        found, start, goal = self._layout.sample_pairs(
            rng, 1, None, None, (self.min_goal_distance, math.inf)
        )
        if not found[0]:
            raise MapError(
                f"map '{self.grid_map.name}' has no two reachable free positions {self.min_goal_distance} m apart for a robot of radius {self.robot_radius} m"
            )
        return Episode(
            self.grid_map, np.array([*start[0], rng.uniform(-np.pi, np.pi)]), goal[0], index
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
    cls.name: cls for cls in (Sparse, Dense, Spiral, Zigzag, Hybrid, Enclosure, Nested, FromMap)
}
PAPER_SCENARIOS = ("sparse", "dense", "spiral", "zigzag", "hybrid")


def make_scenario(name: str | Scenario, **kwargs) -> Scenario:
    """Build a scenario by name (``sparse``, ``dense``, ``spiral``, ``zigzag``, ``hybrid``,
    ``from_map``); a Scenario instance passes through."""
    if isinstance(name, Scenario):
        return name
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario '{name}'; choose one of {sorted(SCENARIOS)}")
    if name == "from_map" and "grid_map" not in kwargs:
        kwargs = _from_map_files(**kwargs)
    return SCENARIOS[name](**kwargs)


def _from_map_files(map=None, resolution: float = 0.05, tasks=None, **kwargs) -> dict:
    """FromMap's arguments from files: ``map`` (ROS YAML or gray image at ``resolution`` m/px)
    and ``tasks`` (a CSV path, see :func:`afst_rl.world.tasks.load_tasks`, or rows)."""
    from afst_rl.world.tasks import load_tasks

    if map is None:
        raise ValueError(
            "scenario=from_map needs map=path/to/map.yaml (ROS map_server) or a gray image"
        )
    if isinstance(tasks, (str, Path)):
        tasks = load_tasks(tasks)
    return {"grid_map": GridMap.load(map, resolution), "tasks": tasks, **kwargs}
