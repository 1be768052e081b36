"""bf16 against fp32, the learning A/B of issue 22: runs of 0.5 M decisions on sparse with the
cpu preset (fp32 and bf16, seeds 0 and 1), validated every 5 epochs on the fixed validation set
(seed 10000), then one figure of their validation curves and a table.

    .venv/bin/python experiments/precision_ab.py --train     # the runs that are missing (resumable)
    .venv/bin/python experiments/precision_ab.py             # figure + table from runs/precision_ab

bf16 is "within the spread" when its mean validation SR over the last ``--last`` validations
lies in [min, max] of the two fp32 seeds' (the README's criterion for the default).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

from afst_rl.evaluation.curves import read_scalar
from afst_rl.figures import pyplot, save_figure

RUNS = {
    "fp32 seed 0": ("fp32", 0),
    "bf16 seed 0": ("bf16", 0),
    "fp32 seed 1": ("fp32", 1),
    "bf16 seed 1": ("bf16", 1),
}
TOTAL = 500_000  # decisions per run (123 epochs of 4096)


def run_dir(root: Path, precision: str, seed: int) -> Path:
    return root / f"{precision}_seed{seed}"


def train_missing(root: Path) -> None:
    """Train (or continue, resume=auto) each run of :data:`RUNS`, one after the other."""
    exe = Path(sys.executable).with_name("afst-train")
    for precision, seed in RUNS.values():
        cmd = [
            str(exe),
            f"precision={precision}",
            f"seed={seed}",
            f"total_frames={TOTAL}",
            "max_wall_time=null",
            "eval_every=5",
            "resume=auto",
            f"hydra.run.dir={run_dir(root, precision, seed)}",
        ]
        print("+", " ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)


def summarise(root: Path, last: int) -> list[dict]:
    rows = []
    for label, (precision, seed) in RUNS.items():
        d = run_dir(root, precision, seed)
        val = read_scalar(d, "val_success_rate")
        wall = read_scalar(d, "wall_time")
        if not len(val):
            continue
        best = int(np.argmax(val[:, 1]))
        rows.append(
            {
                "label": label,
                "dir": d,
                "val": val,
                "decisions": int(wall[-1, 0]),
                "wall_s": float(wall[-1, 1]),
                "best": float(val[best, 1]),
                "best_at": int(val[best, 0]),
                "last_mean": float(val[-last:, 1].mean()),
            }
        )
    return rows


def verdict(rows: list[dict]) -> str:
    """Whether each bf16 seed's mean of the last validations lies within the fp32 seeds'
    [min, max] (the README's criterion for making bf16 the default)."""
    fp32 = [r["last_mean"] for r in rows if r["label"].startswith("fp32")]
    bf16 = {r["label"]: r["last_mean"] for r in rows if r["label"].startswith("bf16")}
    if len(fp32) < 2 or not bf16:
        return "incomplete: need two fp32 seeds and a bf16 seed"
    low, high = min(fp32), max(fp32)
    each = [
        f"{label} {value:.3f} {'within' if low <= value <= high else 'outside'}"
        for label, value in bf16.items()
    ]
    inside = all(low <= value <= high for value in bf16.values())
    return (
        f"fp32 spread [{low:.3f}, {high:.3f}]; "
        + ", ".join(each)
        + f": bf16 is {'within' if inside else 'not within'} the fp32 spread"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--train", action="store_true", help="train the missing runs first")
    p.add_argument("--runs", default="runs/precision_ab", help="folder of the three runs")
    p.add_argument("--last", type=int, default=5, help="validations averaged at the end")
    p.add_argument("--out", default="results/precision", help="figure and table folder")
    a = p.parse_args()
    root, out = Path(a.runs), Path(a.out)
    if a.train:
        train_missing(root)
    rows = summarise(root, a.last)
    if not rows:
        sys.exit(f"error: no run with validation logs under {root}; run with --train first")
    out.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for r in rows:
        wall = read_scalar(r["dir"], "wall_time")
        x_wall = np.interp(r["val"][:, 0], wall[:, 0], wall[:, 1]) / 60
        axes[0].plot(r["val"][:, 0] / 1e6, r["val"][:, 1], marker=".", label=r["label"])
        axes[1].plot(x_wall, r["val"][:, 1], marker=".", label=r["label"])
    axes[0].set_xlabel("decisions [millions]")
    axes[1].set_xlabel("training wall time [min] (2 cores)")
    for ax in axes:
        ax.set_ylabel("validation SR (100 sparse episodes)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("fp32 against bf16 mixed precision, cpu preset on sparse", fontsize=10)
    figure = save_figure(fig, out / "validation_curves.png", dpi=110)
    lines = [
        "| run | decisions | wall time [s] | decisions/s | best validation SR (at decisions) "
        f"| mean of the last {a.last} validations |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['decisions']:,} | {r['wall_s']:.0f} | "
            f"{r['decisions'] / r['wall_s']:.0f} | {r['best']:.2f} ({r['best_at']:,}) | "
            f"{r['last_mean']:.3f} |"
        )
    text = "\n".join(lines) + f"\n\n{verdict(rows)}.\n"
    (out / "ab.md").write_text(text)
    print(text + f"\n{figure}")


if __name__ == "__main__":
    main()
