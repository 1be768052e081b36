"""Two probes of where and why a policy fails the spiral (the escape evidence of issue 7).

.venv/bin/python experiments/spiral_probe.py --checkpoint checkpoints/afst.pt [--sample]

Starts along the route: each episode of the scenario's stream (validation seed 10000 by default) keeps its map and goal;
its start moves to the point a fraction f of the way along the shortest collision-free route
(the cell path that keeps to the middle of corridors), heading along the route. f = 0
is the episode's own start (up to the heading); f near 1 leaves only the last stretch. The table
says, per f, how often the policy arrives: where success jumps from 0 is where the trap is,
and how much of the timed-out episodes it spends turning on the spot.

Corridor width: the same episodes on spirals of wider pitch (the scenario's is 1 m between
wall centrelines, 0.75 m corridors; the start and goal regions stay), to separate "cannot
leave the dead end" from "cannot drive a narrow corridor". At 1.3 m the outer arm meets the
room's top wall; the route in (left side, top corridor, right corridor, chamber) is unchanged.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from afst_rl.episodes import outcome_text, run_episodes
from afst_rl.evaluation.durations import plot_duration_trajectories
from afst_rl.evaluation.policies import load_learned
from afst_rl.training.factory import make_env
from afst_rl.world import Episode, Scenario, make_scenario
from afst_rl.world.paths import shortest_path
from afst_rl.world.scenarios import WALL, SpiralNarrow, _square_spiral


class StartAlongRoute(Scenario):
    """``base``'s episodes with the start moved ``fraction`` of the way along the route
    (the shortest path that keeps to the middle of corridors), heading along it.

    Args:
        base: the scenario whose maps and goals are kept.
        fraction: position of the start along the route, in [0, 1); 0 keeps the episode's own
            start and heading.
    """

    name = "start_along_route"

    def __init__(self, base: Scenario, fraction: float) -> None:
        super().__init__(base.robot_radius, base.margin)
        if not 0.0 <= fraction < 1.0:
            raise ValueError(f"fraction must be in [0, 1), got {fraction}")
        self.base, self.fraction = base, fraction

    @property
    def map_shape(self) -> tuple[int, int]:
        return self.base.map_shape

    def episode(self, seed: int, index: int) -> Episode:
        ep = self.base.episode(seed, index)
        if self.fraction == 0.0:
            return ep
        route = shortest_path(ep.grid_map, ep.start[:2], ep.goal, self._clear, keep_clear=True)
        if route is None:
            raise ValueError(f"episode {index}: no route of clearance {self._clear} m to its goal")
        steps = np.linalg.norm(np.diff(route, axis=0), axis=-1)
        along = np.concatenate([[0.0], np.cumsum(steps)])
        k = min(int(np.searchsorted(along, self.fraction * along[-1])), len(route) - 2)
        ahead = route[min(k + 4, len(route) - 1)] - route[k]
        start = np.array([*route[k], math.atan2(ahead[1], ahead[0])])
        return Episode(ep.grid_map, start, ep.goal.copy(), index)


def spiral_of_pitch(pitch: float) -> SpiralNarrow:
    """The narrow spiral (``spiral_narrow``, the ``spiral`` of issue 7) with ``pitch`` metres between its wall centrelines (1.0 in the
    paper-geometry scenario), centred a little higher so that the widest still fits."""

    class WiderSpiral(SpiralNarrow):
        walls = _square_spiral((3.0, 2.9), pitch, first=1, last=7)

    return WiderSpiral()


def success(scenario: Scenario, loaded, episodes: int, seed: int, sample: bool):
    """EvalSummary of episodes 0..episodes-1, each recorded with its path and commands."""
    env = make_env(
        scenario, num_envs=min(episodes, 100), seed=seed, action=loaded.action, track_return=False
    )
    return run_episodes(
        env,
        loaded.policy,
        episodes,
        deterministic=not sample,
        record_paths=episodes,
        sample_seed=seed,
    )


def turning_in_place(records) -> str:
    """Median over the timed-out episodes of the share of their decisions that turn on the
    spot (v < 0.02 m/s, |omega| > 0.85 rad/s, near the 0.9 limit); '-' without timeouts."""
    commands = [np.asarray(r.commands) for r in records if r.timeout and r.commands is not None]
    shares = [
        float(np.mean((c[:, 0] < 0.02) & (np.abs(c[:, 1]) > 0.85))) for c in commands if len(c)
    ]
    return f"{np.median(shares):.0%}" if shares else "-"


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--checkpoint", default="checkpoints/afst.pt")
    p.add_argument("--scenario", default="spiral_narrow")
    p.add_argument("--fractions", type=float, nargs="+", default=[0, 0.2, 0.4, 0.6, 0.8, 0.9])
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=10_000)
    p.add_argument("--pitches", type=float, nargs="+", default=[1.0, 1.1, 1.2, 1.3], help="[m]")
    p.add_argument("--sample", action="store_true", help="sampled policy instead of the mean")
    p.add_argument("--figure", help="PNG: episode 0 from each start, points coloured by d")
    a = p.parse_args()
    loaded = load_learned(a.checkpoint)
    base = make_scenario(a.scenario)
    print(
        f"{a.checkpoint}, {a.scenario}, {'sampled' if a.sample else 'mean'} policy, "
        f"seed {a.seed}, {a.episodes} episodes per start\n"
    )
    print(
        "| start at fraction of the route | SR | collisions | timeouts | "
        "decisions turning in place, timeouts (median) |"
    )
    print("|---|---|---|---|---|")
    panels = []
    for f in a.fractions:
        scenario = StartAlongRoute(base, f)
        s = success(scenario, loaded, a.episodes, a.seed, a.sample)
        print(
            f"| {f:.1f} | {s.success_rate:.3f} | {s.collision_rate:.3f} | {s.timeout_rate:.3f} | "
            f"{turning_in_place(s.records)} |"
        )
        record = min(s.records, key=lambda r: r.index)  # episode 0, recorded with its path
        title = f"start at {f:.0%}: {outcome_text(record.arrived, record.collided)}, "
        title += f"{record.decisions} decisions"
        panels.append(
            {"episode": scenario.episode(a.seed, record.index), "record": record, "title": title}
        )
    if a.figure:
        print(plot_duration_trajectories(panels, a.figure, max_tau=loaded.action.duration_cap))
    if a.scenario != "spiral_narrow":
        return
    print("\n| spiral pitch [m] | corridor [m] | SR | collisions | timeouts |")
    print("|---|---|---|---|---|")
    for pitch in a.pitches:
        s = success(spiral_of_pitch(pitch), loaded, a.episodes, a.seed, a.sample)
        print(
            f"| {pitch:.2f} | {pitch - WALL:.2f} | {s.success_rate:.3f} | "
            f"{s.collision_rate:.3f} | {s.timeout_rate:.3f} |"
        )


if __name__ == "__main__":
    main()
