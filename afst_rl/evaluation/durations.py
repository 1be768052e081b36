"""Where the policy takes long and short steps: decision points in trap states against open space.

A decision point is a *trap* state when the straight segment from the robot to the goal is blocked
(some point on it has less clearance than the robot radius): greedy motion towards the goal runs
into a wall there, the local minimum of the paper. Otherwise it is *open*. The figures are the
paper's Fig. 3 with the planning points coloured by the executed duration, and a histogram of
durations in the two kinds of state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afst_rl.evaluation.render import arc_points
from afst_rl.figures import pyplot, save_figure
from afst_rl.world import GridMap


def line_blocked(
    grid_map: GridMap, xy: np.ndarray, goal: np.ndarray, radius: float, step: float = 0.025
) -> np.ndarray:
    """[K] bool: does the segment from each ``xy`` [K, 2] to ``goal`` [2] pass closer than
    ``radius`` [m] to an obstacle (checked every ``step`` m)?"""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    goal = np.asarray(goal, dtype=np.float64).reshape(2)
    length = np.linalg.norm(goal - xy, axis=1)
    count = max(2, int(np.ceil(length.max(initial=0.0) / step)) + 1)
    t = np.linspace(0.0, 1.0, count)
    points = xy[:, None, :] + t[None, :, None] * (goal - xy)[:, None, :]  # [K, P, 2]
    clearance = grid_map.clearance_at(points.reshape(-1, 2)).reshape(len(xy), count)
    return (clearance < radius).any(axis=1)


def split_durations(episodes, records, robot_radius: float = 0.17) -> dict[str, np.ndarray]:
    """Executed durations [s] of every recorded decision, split into ``"trap"`` and ``"open"``.

    Args:
        episodes: the scenario's :class:`~afst_rl.world.Episode` for each record.
        records: :class:`~afst_rl.episodes.EpisodeRecord` with ``poses`` and ``commands``.
    """
    trap, open_ = [], []
    for episode, record in zip(episodes, records, strict=True):
        if record.commands is None or len(record.commands) == 0:
            continue
        blocked = line_blocked(episode.grid_map, record.poses[:-1, :2], episode.goal, robot_radius)
        tau = record.commands[:, 2]
        trap.append(tau[blocked])
        open_.append(tau[~blocked])
    cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0)  # noqa: E731
    return {"trap": cat(trap), "open": cat(open_)}


def plot_duration_histogram(durations: dict[str, np.ndarray], out: str | Path, title: str) -> Path:
    """Histogram of the executed durations in trap and open states (density, shared bins)."""
    plt = pyplot()

    top = max([4.0] + [float(v.max()) for v in durations.values() if len(v)])
    bins = np.linspace(0.0, top, 41)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for name, color in (("open", "tab:blue"), ("trap", "tab:red")):
        tau = durations[name]
        if len(tau):
            label = f"{name}: {len(tau)} decisions, median {np.median(tau):.2f} s"
            ax.hist(tau, bins=bins, density=True, alpha=0.55, color=color, label=label)
    ax.set_xlabel("executed duration d [s]")
    ax.set_ylabel("density")
    ax.set_title(title)
    ax.legend()
    return save_figure(fig, out, dpi=120)


def plot_duration_trajectories(panels: list[dict], out: str | Path, max_tau: float = 4.0) -> Path:
    """One panel per episode: the map, the driven path, and the planning points coloured by the
    executed duration (the paper's Fig. 3).

    Args:
        panels: dicts with ``episode`` (an Episode), ``record`` (its EpisodeRecord, recorded
            with paths) and ``title``.
        max_tau: top of the colour scale [s].
    """
    plt = pyplot()

    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.4), squeeze=False)
    scatter = None
    for ax, panel in zip(axes[0], panels, strict=True):
        episode, record = panel["episode"], panel["record"]
        grid = episode.grid_map
        width, height = grid.size
        x0, y0 = grid.origin[0], grid.origin[1]
        ax.imshow(
            grid.occupancy > 0,
            cmap="Greys",
            origin="upper",
            extent=(x0, x0 + width, y0, y0 + height),
            interpolation="nearest",
        )
        if record.commands is not None and len(record.commands):
            path = arc_points(record.poses[:-1], record.commands)
            ax.plot(path[:, 0], path[:, 1], color="orange", lw=1.2)
            scatter = ax.scatter(
                record.poses[:-1, 0],
                record.poses[:-1, 1],
                c=record.commands[:, 2],
                cmap="viridis",
                vmin=0.0,
                vmax=max_tau,
                s=14,
                zorder=3,
            )
        ax.plot(*episode.start[:2], "o", color="tab:green", ms=8)
        ax.plot(*episode.goal, "*", color="tab:blue", ms=12)
        ax.set_title(panel["title"], fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    if scatter is not None:
        fig.colorbar(scatter, ax=axes[0].tolist(), label="duration d [s]", shrink=0.8)
    return save_figure(fig, out, dpi=110, tight=False)
