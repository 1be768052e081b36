"""Training curves of shipped or local runs.

.venv/bin/python experiments/plot_curves.py afst=runs/afst_cpu camdrl=runs/camdrl --out results/training_curves.png
"""

from __future__ import annotations

import argparse

from afst_rl.evaluation.curves import plot_training_curves


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("runs", nargs="+", help="label=run_dir")
    p.add_argument("--out", default="results/training_curves.png")
    a = p.parse_args()
    runs = dict(r.split("=", 1) for r in a.runs)
    print(plot_training_curves(runs, a.out))


if __name__ == "__main__":
    main()
