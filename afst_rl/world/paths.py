"""Shortest collision-free paths and straight-line checks on grid maps (scenario statistics).

The shortest path is the 8-connected minimum-cost path (steps of 1 and sqrt(2) cells) over the
cells where a disc of the robot radius is collision-free, found by scikit-image's
``MCP_Geometric`` (Dijkstra on the grid). It is the length a planner on the inflated grid would
drive: a lower bound of what a real robot drives, which the paper's appendix Table F reports
as the mean trajectory length per scenario.
"""

from __future__ import annotations

import numpy as np
from skimage.graph import MCP_Geometric

from afst_rl.world.grid_map import GridMap


def _cell(grid: GridMap, xy: np.ndarray) -> tuple[int, int]:
    r, c = np.rint(grid.world_to_pixel(np.asarray(xy, dtype=np.float64)[:2])).astype(int)
    return int(r), int(c)


def shortest_path(
    grid: GridMap,
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    radius: float,
    keep_clear: bool = False,
) -> np.ndarray | None:
    """Cell centres [K, 2] (world x, y [m]) of the shortest 8-connected path from the start's
    cell to the goal's cell through cells with clearance >= ``radius``; None if there is none.
    ``keep_clear``: each cell costs 1 / its clearance [1/m] instead of 1, so the path keeps to
    the middle of corridors instead of hugging their walls."""
    free = grid.inflated_free(radius)
    step = 1.0 / np.maximum(grid.clearance, 1e-3) if keep_clear else 1.0
    costs = np.where(free, step, np.inf)
    a, b = _cell(grid, start_xy), _cell(grid, goal_xy)
    if not (np.isfinite(costs[a]) and np.isfinite(costs[b])):
        return None
    mcp = MCP_Geometric(costs, fully_connected=True)
    cumulative, _ = mcp.find_costs([a], [b])
    if not np.isfinite(cumulative[b]):
        return None
    return grid.pixel_to_world(np.array(mcp.traceback(b), dtype=np.float64))


def path_length(path: np.ndarray | None) -> float:
    """Length of a polyline [K, 2] [m]; inf for None (no path)."""
    if path is None:
        return float("inf")
    return float(np.linalg.norm(np.diff(path, axis=0), axis=-1).sum())


def segment_blocked(occupancy: np.ndarray, grid: GridMap, a_xy, b_xy) -> bool:
    """Whether the straight segment a -> b [m] passes through an occupied cell of ``occupancy``
    (uint8 [H, W] on ``grid``'s cells, e.g. ``grid.occupancy`` or a scenario's fixed walls),
    sampled every quarter cell."""
    a = np.asarray(a_xy, dtype=np.float64)[:2]
    b = np.asarray(b_xy, dtype=np.float64)[:2]
    n = max(2, int(np.ceil(4 * np.linalg.norm(b - a) / grid.resolution)) + 1)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    rc = np.rint(grid.world_to_pixel(pts)).astype(int)
    h, w = occupancy.shape
    rc[:, 0] = rc[:, 0].clip(0, h - 1)
    rc[:, 1] = rc[:, 1].clip(0, w - 1)
    return bool(occupancy[rc[:, 0], rc[:, 1]].any())
