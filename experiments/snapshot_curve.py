"""Success rate of a run's snapshots (afst-train snapshot_every=N) per scenario, against the
decisions they were trained for: a table and a figure.

    .venv/bin/python experiments/snapshot_curve.py runs/escape2/recipe_mid_seed1 --episodes 100

Each snapshot (RUN/snapshots/epoch_<E>.pt) is evaluated by afst-eval's own evaluation: mean
policy, Mode1, the validation stream (seed 10000) unless --seed, on the paper's five scenarios
and spiral_narrow. Its rows are kept in RUN/snapshot_eval/<snapshot>.e<episodes>.s<seed>.csv, so
a rerun evaluates only the snapshots that are new. Writes RUN/snapshot_eval/snapshots.md and
snapshots.png. The table ends with the mean and the range of the last --last snapshots: one
checkpoint of a run is a noisy measure of it off its training scenario (issue 23).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from afst_rl.checkpoint import load_checkpoint, write_text_atomic
from afst_rl.evaluation.cli import compose_eval, evaluate_method
from afst_rl.evaluation.policies import policy_name
from afst_rl.evaluation.tables import read_csv, write_csv
from afst_rl.figures import pyplot, save_figure
from afst_rl.training.run import SNAPSHOTS, run_snapshots
from afst_rl.world import PAPER_SCENARIOS

SCENARIOS = (*PAPER_SCENARIOS, "spiral_narrow")


def evaluate_snapshot(path: Path, cache: Path, episodes: int, seed: int, threads: int) -> dict:
    """{scenario: SR} of one snapshot, from ``cache`` when it was evaluated before (and the
    snapshot has not been written again since, as a resumed run rewrites the ones it retrains)."""
    if not cache.is_file() or cache.stat().st_mtime < path.stat().st_mtime:
        cfg = load_checkpoint(path)["config"]
        method = policy_name(cfg["method"], cfg.get("ablation", "none"))
        cfg = compose_eval(
            [
                f"method={method}",
                f"checkpoint={path}",
                f"label={path.stem}",
                f"seed={seed}",
                f"episodes={episodes}",
                f"scenarios=[{','.join(SCENARIOS)}]",
                "figures=0",
                f"threads={threads}",
                f"output_dir={cache.parent}",
            ]
        )
        write_csv(evaluate_method(cfg), cache)  # atomic: a kill never leaves it cut short
    return {r["scenario"]: float(r["success_rate"]) for r in read_csv(cache)}


def markdown(
    names: list[str], decisions: list[int], rates: list[dict], last: int, episodes: int, seed: int
) -> str:
    """The table: one row per snapshot (``names``), then the mean and [min, max] of the last
    ``last``."""
    head = "| snapshot | decisions | " + " | ".join(SCENARIOS) + " | average (five) |"
    lines = [
        f"Stream seed {seed}, {episodes} episodes per scenario, Mode1, mean policy. The average "
        "is over the paper's five (spiral_narrow beside them).",
        "",
        head,
        "|" + "---|" * (len(SCENARIOS) + 3),
    ]
    table = np.array([[r[s] for s in SCENARIOS] for r in rates])  # [snapshots, scenarios]
    average = table[:, : len(PAPER_SCENARIOS)].mean(1)
    for name, d, row, avg in zip(names, decisions, table, average, strict=True):
        cells = " | ".join(f"{v:.3f}" for v in row)
        lines.append(f"| {name} | {d / 1e6:.2f} M | {cells} | {avg:.3f} |")
    k = min(last, len(rates))
    tail, tail_avg = table[-k:], average[-k:]
    cells = " | ".join(f"{c.mean():.3f} [{c.min():.2f}, {c.max():.2f}]" for c in tail.T)
    lines.append(
        f"| last {k}: mean [min, max] | | {cells} | "
        f"{tail_avg.mean():.3f} [{tail_avg.min():.2f}, {tail_avg.max():.2f}] |"
    )
    return "\n".join(lines) + "\n"


def plot(decisions: list[int], rates: list[dict], title: str, out: Path) -> Path:
    """SR per scenario (and the five's average, black) against training decisions."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    x = np.array(decisions) / 1e6
    for s in SCENARIOS:
        ax.plot(x, [r[s] for r in rates], marker=".", label=s)
    average = [np.mean([r[s] for s in PAPER_SCENARIOS]) for r in rates]
    ax.plot(x, average, color="black", linewidth=2.5, label="average (five)")
    ax.set(xlabel="decisions [millions]", ylabel="success rate", ylim=(-0.02, 1.02), title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return save_figure(fig, out)


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("run", type=Path, help="a run folder with snapshots/ (snapshot_every=N)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=10_000)
    p.add_argument("--last", type=int, default=5, help="snapshots in the closing mean")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, help="folder for the table and figure (RUN/snapshot_eval)")
    a = p.parse_args()
    if a.last < 1:
        p.error(f"--last {a.last}: the closing mean needs at least 1 snapshot")
    snapshots = [path for _, path in run_snapshots(a.run)]
    if not snapshots:
        p.error(
            f"no snapshots in {a.run / SNAPSHOTS}: train (or resume) the run with "
            "snapshot_every=N to keep one every N epochs"
        )
    out = a.out or a.run / "snapshot_eval"
    decisions, rates = [], []
    for i, path in enumerate(snapshots):
        cache = a.run / "snapshot_eval" / f"{path.stem}.e{a.episodes}.s{a.seed}.csv"
        rates.append(evaluate_snapshot(path, cache, a.episodes, a.seed, a.threads))
        decisions.append(int(load_checkpoint(path)["counters"]["frames"]))
        average = np.mean([rates[-1][s] for s in PAPER_SCENARIOS])
        print(f"[{i + 1}/{len(snapshots)}] {path.name}: average {average:.3f}", flush=True)
    names = [path.stem for path in snapshots]
    table = markdown(names, decisions, rates, a.last, a.episodes, a.seed)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "snapshots.md", table)
    print(table)
    print(plot(decisions, rates, f"snapshots of {a.run.name}", out / "snapshots.png"))


if __name__ == "__main__":
    main()
