"""Scenario statistics against the paper, and a preview figure (``afst-scenarios``).

Per scenario, over the first N episodes of a seed: the shortest collision-free path (see
:mod:`afst_rl.world.paths`), its mean, min and max, and the fraction of straight start-goal lines
that cross an obstacle (any, and the scenario's fixed walls). The target range of the mean is
[0.75, 1.0] x min(AFST, GO-DWA) of the paper's appendix Table F (mean trajectory lengths).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from afst_rl.figures import pyplot, save_figure
from afst_rl.world.paths import path_length, segment_blocked, shortest_path
from afst_rl.world.scenarios import Episode, Scenario

# appendix Table F: mean trajectory length [m] of (AFST, GO-DWA) over the 500 test episodes
PAPER_PATH_LENGTH = {
    "sparse": (8.67, 9.56),
    "dense": (4.47, 4.44),
    "spiral": (11.5, 12.6),
    "zigzag": (14.7, 12.8),
    "hybrid": (15.5, 13.1),
}


def target_range(name: str) -> tuple[float, float] | None:
    """[0.75, 1.0] x min(AFST, GO-DWA) of Table F [m], or None for a scenario not in the paper."""
    if name not in PAPER_PATH_LENGTH:
        return None
    ref = min(PAPER_PATH_LENGTH[name])
    return 0.75 * ref, ref


@dataclass(frozen=True)
class ScenarioStats:
    """Shortest-path statistics of ``episodes`` episodes of one scenario.

    Args:
        name: scenario name. episodes: how many. seed: their seed.
        mean, min, max: shortest collision-free path length [m].
        straight: mean straight-line start-goal distance [m].
        blocked: fraction of straight start-goal lines through any obstacle.
        wall_blocked: fraction through the scenario's fixed walls and boxes (0 without any).
    """

    name: str
    episodes: int
    seed: int
    mean: float
    min: float
    max: float
    straight: float
    blocked: float
    wall_blocked: float

    @property
    def in_range(self) -> bool | None:
        """Whether the mean lies in the paper's target range (None if there is none)."""
        target = target_range(self.name)
        return None if target is None else target[0] <= self.mean <= target[1]


def fixed_walls(scenario: Scenario) -> np.ndarray | None:
    """uint8 [H, W] of a scenario's fixed walls and boxes (border included), or None."""
    return getattr(scenario, "fixed_occupancy", None)


def episode_paths(scenario: Scenario, seed: int, count: int) -> list[tuple[Episode, np.ndarray]]:
    """The first ``count`` episodes of ``seed`` with their shortest paths [K, 2] [m]."""
    out = []
    for ep in scenario.episodes(seed, count):
        path = shortest_path(ep.grid_map, ep.start, ep.goal, scenario.robot_radius)
        if path is None:
            raise RuntimeError(
                f"{scenario.name} seed {seed} episode {ep.index}: the goal cannot be reached"
            )
        out.append((ep, path))
    return out


def survey(scenario: Scenario, seed: int = 100000, count: int = 500) -> ScenarioStats:
    """Shortest-path statistics of the first ``count`` episodes of ``seed``."""
    paths = episode_paths(scenario, seed, count)
    lengths = np.array([path_length(p) for _, p in paths])
    walls = fixed_walls(scenario)
    blocked = [segment_blocked(e.grid_map.occupancy, e.grid_map, e.start, e.goal) for e, _ in paths]
    wall_blocked = [
        walls is not None and segment_blocked(walls, e.grid_map, e.start, e.goal) for e, _ in paths
    ]
    straight = [float(np.hypot(*(e.goal - e.start[:2]))) for e, _ in paths]
    return ScenarioStats(
        scenario.name,
        count,
        seed,
        float(lengths.mean()),
        float(lengths.min()),
        float(lengths.max()),
        float(np.mean(straight)),
        float(np.mean(blocked)),
        float(np.mean(wall_blocked)),
    )


def format_table(rows: list[ScenarioStats]) -> str:
    """Markdown table of survey rows, with the paper's target range of the mean."""
    lines = [
        "| scenario | episodes | mean [m] | min [m] | max [m] | paper range [m] | in range | straight [m] | blocked | by fixed walls |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        target = target_range(r.name)
        rng = "-" if target is None else f"{target[0]:.1f}-{target[1]:.1f}"
        ok = {None: "-", True: "yes", False: "NO"}[r.in_range]
        lines.append(
            f"| {r.name} | {r.episodes} | {r.mean:.2f} | {r.min:.2f} | {r.max:.2f} | {rng} | {ok} "
            f"| {r.straight:.2f} | {r.blocked:.3f} | {r.wall_blocked:.3f} |"
        )
    return "\n".join(lines)


def preview(scenarios: list[Scenario], seed: int, per_scenario: int, out: str | Path) -> Path:
    """PNG of the first ``per_scenario`` episodes of each scenario (one row each): obstacles,
    start (green, with heading), goal (red), shortest path (blue), straight line (dashed)."""
    plt = pyplot()

    fig, axes = plt.subplots(
        len(scenarios),
        per_scenario,
        figsize=(2.6 * per_scenario, 2.7 * len(scenarios)),
        squeeze=False,
    )
    for row, scenario in zip(axes, scenarios, strict=True):
        for ax, (ep, path) in zip(row, episode_paths(scenario, seed, per_scenario), strict=True):
            grid = ep.grid_map
            w, h = grid.size
            ox, oy = grid.origin
            ax.imshow(
                1 - grid.occupancy,
                cmap="gray",
                vmin=-0.3,
                vmax=1,
                extent=(ox, ox + w, oy, oy + h),
                interpolation="nearest",
            )
            ax.plot(path[:, 0], path[:, 1], color="tab:blue", lw=1.5)
            ax.plot(*zip(ep.start[:2], ep.goal, strict=True), "--", color="tab:orange", lw=0.8)
            x, y, theta = ep.start
            ax.plot(x, y, "o", color="tab:green", ms=6)
            ax.arrow(x, y, 0.4 * np.cos(theta), 0.4 * np.sin(theta), color="tab:green", width=0.04)
            ax.plot(*ep.goal, "*", color="tab:red", ms=10)
            ax.set_xlim(ox, ox + w)
            ax.set_ylim(oy, oy + h)
            ax.set_title(f"{scenario.name} #{ep.index}: {path_length(path):.1f} m", fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"seed {seed}: shortest collision-free paths (blue), straight lines (dashed)")
    return save_figure(fig, out, dpi=90)
