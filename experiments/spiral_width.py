"""Success rate against the spiral's clear corridor width (issue 23, an evaluation-only sweep).

.venv/bin/python experiments/spiral_width.py [--widths 0.75 0.9 ...] [--episodes 100]

The spiral family is :class:`afst_rl.world.scenarios.Spiral` (``corridor=`` its clear corridor
width; the default ``spiral`` is 1.3 m): the same goal region at every width, the start the same
distance below the cup's wall. Each method runs the same episodes of the validation stream
(seed 10000) at every width, mean policy. Writes a table (markdown and CSV) and a figure of SR
against width; prints a progress line per cell with its wall time.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from afst_rl.cpu import configure_threads
from afst_rl.envs import NavigationEnv
from afst_rl.episodes import run_episodes
from afst_rl.evaluation.cli import batch_invariant
from afst_rl.evaluation.policies import make_policy
from afst_rl.figures import pyplot, save_figure
from afst_rl.training.factory import make_env
from afst_rl.world.scenarios import Spiral
from afst_rl.world.survey import survey

WIDTHS = (0.75, 0.9, 1.05, 1.2, 1.3, 1.45, 1.6)  # [m]; 1.3 is the default spiral
METHODS = {"afst": "checkpoints/afst.pt", "go_dwa": "checkpoints/go_dwa.pt", "dwa": None}


def sweep(methods: dict, widths, episodes: int, seed: int) -> list[dict]:
    """One row per (width, method): SR, collision and timeout rates, reach time [s], and the
    width's mean shortest path [m] over the same episodes."""
    rows = []
    for width in widths:
        scenario = Spiral(corridor=width)
        path = survey(scenario, seed, episodes).mean
        for method, checkpoint in methods.items():
            loaded = make_policy(method, checkpoint)
            kw = dict(num_envs=min(episodes, 100), seed=seed)
            if loaded.action is None:
                env = NavigationEnv(scenario, **kw)
            else:
                env = make_env(scenario, action=loaded.action, track_return=False, **kw)
            t0 = time.perf_counter()
            s = run_episodes(env, batch_invariant(loaded.policy), episodes)
            rows.append(
                {
                    "corridor_m": width,
                    "method": loaded.name,
                    "episodes": s.episodes,
                    "success_rate": s.success_rate,
                    "collision_rate": s.collision_rate,
                    "timeout_rate": s.timeout_rate,
                    "reach_time_s": s.reach_time,
                    "shortest_path_m": path,
                }
            )
            print(
                f"corridor {width:.2f} m  {loaded.name:7s} SR {s.success_rate:.3f}  "
                f"({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
    return rows


def write(rows: list[dict], out: Path, command: str) -> list[Path]:
    """results table (.md, .csv) and the SR-against-width figure (.png) under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    methods = list(dict.fromkeys(r["method"] for r in rows))
    widths = sorted({r["corridor_m"] for r in rows})
    cell = {(r["corridor_m"], r["method"]): r for r in rows}
    with open(out / "spiral_width.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        f"Made by `{command}`.",
        "",
        "| corridor [m] | shortest path [m] | " + " | ".join(f"{m} SR" for m in methods) + " |",
        "|---" * (2 + len(methods)) + "|",
    ]
    for w in widths:
        path = cell[(w, methods[0])]["shortest_path_m"]
        srs = " | ".join(f"{cell[(w, m)]['success_rate']:.3f}" for m in methods)
        lines.append(f"| {w:.2f} | {path:.2f} | {srs} |")
    (out / "spiral_width.md").write_text("\n".join(lines) + "\n")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    for m in methods:
        ax.plot(widths, [cell[(w, m)]["success_rate"] for w in widths], "o-", label=m)
    ax.axvline(Spiral().corridor, color="0.6", ls=":", label="default spiral")
    ax.set(xlabel="clear corridor width [m]", ylabel="success rate", ylim=(-0.03, 1.03))
    ax.set_title("spiral: SR against corridor width (validation, mean policy)", fontsize=9)
    ax.legend(fontsize=8)
    png = save_figure(fig, out / "spiral_width.png")
    return [out / "spiral_width.md", out / "spiral_width.csv", png]


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--widths", type=float, nargs="+", default=list(WIDTHS), help="[m]")
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--afst", default=METHODS["afst"], help="the AFST checkpoint")
    p.add_argument("--seed", type=int, default=10_000, help="validation stream")
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (0 = all cores; 1: afst-eval's default)",
    )
    p.add_argument("--out", default="results/escape/round2")
    argv = sys.argv[1:] if argv is None else argv
    a = p.parse_args(argv)
    configure_threads(a.threads, who="spiral_width")
    command = "python experiments/spiral_width.py " + " ".join(argv)
    checkpoints = {**METHODS, "afst": a.afst}
    rows = sweep({m: checkpoints[m] for m in a.methods}, a.widths, a.episodes, a.seed)
    for path in write(rows, Path(a.out), command.strip()):
        print("wrote", path)


if __name__ == "__main__":
    main()
