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
    p.add_argument("runs", nargs="+", help="label=run_dir (the label may contain '=')")
    p.add_argument("--out", default="results/training_curves.png")
    a = p.parse_args()
    bad = [r for r in a.runs if "=" not in r]
    if bad:
        p.error(f"expected label=run_dir, got {bad}")
    runs = dict(r.rsplit("=", 1) for r in a.runs)  # a path has no "=", a label may
    try:
        print(plot_training_curves(runs, a.out))
    except FileNotFoundError as err:
        p.error(str(err))


if __name__ == "__main__":
    main()
