"""Train on your own map: save a layout as a ROS map, fine-tune the shipped AFST there, and
evaluate it before and after (issue 24).

A user with a ROS map (YAML + PGM) starts at step 2. Here the map is one of our generated
hybrid layouts (never a real ROS map: those are for tests and examples of loading only):

    1. save it:     GridMap.save_ros("outputs/my_map/room.yaml")
    2. before:      afst-eval scenario=from_map map=outputs/my_map/room.yaml episodes=100
    3. fine-tune:   afst-train scenario=from_map map=outputs/my_map/room.yaml \\
                        init_from=checkpoints/afst.pt total_frames=204800 hydra.run.dir=...
    4. after:       afst-eval ... checkpoint=<run>/last.pt

Run:  .venv/bin/python experiments/finetune_on_map.py [--decisions 204800] [--episodes 100]
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
from pathlib import Path

from afst_rl.world import make_scenario

BIN = Path(sys.executable).parent


def evaluate(map_yaml: Path, checkpoint: Path, episodes: int, out: Path) -> dict:
    """afst-eval on random pairs of ``map_yaml`` (seed 100000): the results.csv row."""
    subprocess.run(
        [
            str(BIN / "afst-eval"),
            "scenario=from_map",
            f"map={map_yaml}",
            f"checkpoint={checkpoint}",
            f"episodes={episodes}",
            "figures=2",
            f"output_dir={out}",
        ],
        check=True,
    )
    with (out / "results.csv").open() as f:
        return next(csv.DictReader(f))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--out", default="outputs/my_map", help="folder for the map, run and results")
    p.add_argument("--decisions", type=int, default=204800, help="fine-tuning budget")
    p.add_argument("--episodes", type=int, default=100, help="evaluation episodes")
    p.add_argument("--checkpoint", default="checkpoints/afst.pt", help="policy to fine-tune")
    a = p.parse_args()
    out = Path(a.out)
    run = out / "run"
    if run.exists():
        shutil.rmtree(run)  # a fresh fine-tuning run each time
    layout = make_scenario("hybrid").layout(seed=2024, layout_index=0)
    map_yaml = layout.save_ros(out / "room.yaml")
    print(f"saved {map_yaml} and {map_yaml.with_suffix('.pgm')}")
    before = evaluate(map_yaml, Path(a.checkpoint), a.episodes, out / "eval_before")
    subprocess.run(
        [
            str(BIN / "afst-train"),
            "scenario=from_map",
            f"map={map_yaml}",
            f"init_from={a.checkpoint}",
            f"total_frames={a.decisions}",
            "eval_every=5",
            f"hydra.run.dir={run}",
        ],
        check=True,
    )
    after = evaluate(map_yaml, run / "last.pt", a.episodes, out / "eval_after")
    print(f"\nAFST on {map_yaml} ({a.episodes} random start/goal pairs, test seed 100000):")
    for name, row in (("before", before), (f"after {a.decisions} decisions", after)):
        print(
            f"  {name:>24}: SR {float(row['success_rate']):.2f}, collisions "
            f"{float(row['collision_rate']):.2f}, time-outs {float(row['timeout_rate']):.2f}"
        )


if __name__ == "__main__":
    main()
