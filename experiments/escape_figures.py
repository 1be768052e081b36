"""Fig. 3-style trajectories coloured by duration, and the duration histogram in trap vs open states.

.venv/bin/python experiments/escape_figures.py --checkpoint checkpoints/afst.pt --out results/escape

For each scenario it runs ``--episodes`` fixed episodes (test seed 100000 unless --seed), draws the
first successful one (or the first one) with its planning points coloured by the executed
duration, and pools every decision of every scenario into the trap / open histogram
(trap = the straight line to the goal is blocked; see afst_rl.evaluation.durations).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from afst_rl.episodes import run_episodes
from afst_rl.evaluation.durations import (
    plot_duration_histogram,
    plot_duration_trajectories,
    split_durations,
)
from afst_rl.evaluation.policies import load_learned
from afst_rl.training.factory import make_env
from afst_rl.world import PAPER_SCENARIOS, make_scenario

SCENARIOS = PAPER_SCENARIOS


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--checkpoint", default="checkpoints/afst.pt")
    p.add_argument("--episodes", type=int, default=50, help="episodes per scenario")
    p.add_argument("--seed", type=int, default=100_000)
    p.add_argument(
        "--sample", action="store_true", help="sample actions (seeded) instead of the mean"
    )
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    p.add_argument("--out", default="results/escape")
    a = p.parse_args()
    loaded = load_learned(a.checkpoint)
    cap = loaded.action.duration_cap
    panels, pooled = [], {"trap": [], "open": []}
    for name in a.scenarios:
        scenario = make_scenario(name)
        env = make_env(
            scenario,
            num_envs=min(a.episodes, 50),
            seed=a.seed,
            action=loaded.action,
            track_return=False,
        )
        summary = run_episodes(
            env,
            loaded.policy,
            a.episodes,
            deterministic=not a.sample,
            record_paths=a.episodes,
            sample_seed=a.seed,
        )
        episodes = [scenario.episode(a.seed, r.index) for r in summary.records]
        split = split_durations(episodes, summary.records)
        for k in pooled:
            pooled[k].append(split[k])
        shown = next((i for i, r in enumerate(summary.records) if r.arrived), 0)
        r = summary.records[shown]
        outcome = "arrived" if r.arrived else ("collided" if r.collided else "timed out")
        panels.append(
            {
                "episode": episodes[shown],
                "record": r,
                "title": f"{name} #{r.index}: {outcome}, {r.decisions} decisions, {r.sim_time:.1f} s",
            }
        )
        print(
            f"{name:>7}: SR {summary.success_rate:.3f} over {a.episodes}; median d trap "
            f"{np.median(split['trap']) if len(split['trap']) else float('nan'):.2f} s "
            f"({len(split['trap'])} decisions), open "
            f"{np.median(split['open']) if len(split['open']) else float('nan'):.2f} s "
            f"({len(split['open'])})"
        )
    out = Path(a.out)
    policy = "sampled" if a.sample else "mean"
    print(plot_duration_trajectories(panels, out / f"trajectories_{policy}.png", max_tau=cap))
    durations = {k: np.concatenate(v) for k, v in pooled.items()}
    title = (
        f"{Path(a.checkpoint).name} ({policy} policy), {a.episodes} episodes x {len(a.scenarios)}"
    )
    print(plot_duration_histogram(durations, out / f"durations_{policy}.png", title))


if __name__ == "__main__":
    main()
