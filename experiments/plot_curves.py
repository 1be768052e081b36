"""Training curves of shipped or local runs.

.venv/bin/python experiments/plot_curves.py afst=runs/afst_cpu camdrl=runs/camdrl --out results/training_curves.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from afst_rl.evaluation.curves import plot_training_curves


def split_run(p: argparse.ArgumentParser, text: str) -> tuple[str, str]:
    """``label=run_dir`` -> (label, run_dir). Both may contain "=" (a label "network=mid", a
    sweep's job folder "multirun/reproduce/method=camdrl,seed=1"): the split is the one whose
    right-hand side is an existing folder, or the first "=" when none is."""
    splits = [(text[:i], text[i + 1 :]) for i, c in enumerate(text) if c == "="]
    if not splits:
        p.error(f"expected label=run_dir, got {text!r}")
    existing = [s for s in splits if Path(s[1]).is_dir()]
    if len(existing) > 1:
        options = ", ".join(f"label {a!r}, folder {b!r}" for a, b in existing)
        p.error(f"{text!r} splits into more than one label and folder: {options}; rename one")
    return (existing or splits)[0]


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("runs", nargs="+", help="label=run_dir (the label may contain '=')")
    p.add_argument("--out", default="results/training_curves.png")
    a = p.parse_args()
    runs = dict(split_run(p, r) for r in a.runs)
    try:
        print(plot_training_curves(runs, a.out))
    except FileNotFoundError as err:
        p.error(str(err))


if __name__ == "__main__":
    main()
