"""Training curves from a run's CSV logs (torchrl CSVLogger: logs/train/scalars/<name>.csv)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afst_rl.figures import pyplot, save_figure
from afst_rl.training.logging import read_scalar_csv

CURVES = (
    ("success_rate", "training success rate"),
    ("val_success_rate", "validation success rate (fixed episodes of the training scenario)"),
    ("episode_return", "episode return"),
    ("mean_duration", "mean action duration tau [s]"),
    ("log_std", "policy log-std (mean over the action's dimensions)"),
    ("approx_kl", "approx KL of each epoch's update"),
    ("clip_fraction", "clip fraction of each epoch's update"),
    ("explained_variance", "explained variance of V (before its update)"),
)
COLUMNS = 4  # panels per row of the training-curves figure


def read_scalar(run_dir: str | Path, name: str) -> np.ndarray:
    """[K, 2] (decisions, value) of one logged scalar; empty if it was never logged. A last
    line cut short by a kill is skipped, as a resume's log rewinding skips it."""
    path = Path(run_dir) / "logs" / "train" / "scalars" / f"{name}.csv"
    if not path.is_file():
        return np.zeros((0, 2))
    rows = read_scalar_csv(path)  # the reader a resume uses: a line cut short is skipped
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


def training_log(run_dir: str | Path) -> list[dict]:
    """Every logged scalar of a run merged by decision count: one dict per logged step,
    ``{"frames": decisions, <scalar>: value, ...}``, in step order (validation scalars only on
    the steps that validated). Empty if the run has no CSV logs."""
    scalars = Path(run_dir) / "logs" / "train" / "scalars"
    rows: dict[int, dict] = {}
    for path in sorted(scalars.glob("*.csv")):
        for step, value in read_scalar(run_dir, path.stem):
            rows.setdefault(int(step), {"frames": int(step)})[path.stem] = float(value)
    return [rows[step] for step in sorted(rows)]


def seed_mean_curve(run_dirs, name: str = "val_success_rate") -> dict[str, np.ndarray]:
    """A logged scalar averaged over runs (seeds) at each of its logged points, the runs cut to
    the shortest: ``frames`` (decisions, mean over runs), ``wall_time`` (training wall time [s]
    at that point, mean over runs), ``mean``, ``min`` and ``max`` over runs. Empty arrays when
    no run logged it."""
    curves = [read_scalar(d, name) for d in run_dirs]
    n = min((len(c) for c in curves), default=0)
    if n == 0:
        return {k: np.zeros(0) for k in ("frames", "wall_time", "mean", "min", "max")}
    frames = np.stack([c[:n, 0] for c in curves])
    values = np.stack([c[:n, 1] for c in curves])
    walls = []
    for d, steps in zip(run_dirs, frames, strict=True):
        wall = read_scalar(d, "wall_time")
        walls.append(np.interp(steps, wall[:, 0], wall[:, 1]) if len(wall) else steps * np.nan)
    return {
        "frames": frames.mean(0),
        "wall_time": np.mean(walls, axis=0),
        "mean": values.mean(0),
        "min": values.min(0),
        "max": values.max(0),
    }


def plot_training_curves(run_dirs: dict[str, str | Path], out: str | Path, smooth: int = 5) -> Path:
    """Plot the CURVES of one or more runs (label -> run_dir) into a PNG; a FileNotFoundError
    naming the runs that have no CSV logs (an empty figure would look like a run that learned
    nothing)."""
    missing = [f"{d} (label {label!r})" for label, d in run_dirs.items() if not training_log(d)]
    if missing:
        raise FileNotFoundError(
            "no training logs (logs/train/scalars/*.csv) in: " + ", ".join(missing) + "; give "
            "label=RUN_DIR with the folder that afst-train wrote (hydra.run.dir)"
        )
    plt = pyplot()

    rows = -(-len(CURVES) // COLUMNS)
    fig, grid = plt.subplots(rows, COLUMNS, figsize=(4.2 * COLUMNS, 3.4 * rows), squeeze=False)
    axes = list(grid.flat)
    for ax in axes[len(CURVES) :]:
        ax.set_visible(False)
    for ax, (name, title) in zip(axes, CURVES, strict=False):
        for label, run_dir in run_dirs.items():
            data = read_scalar(run_dir, name)
            if not len(data):
                continue
            x, y = data[:, 0] / 1e6, data[:, 1]
            if smooth > 1 and len(y) > smooth and not name.startswith("val_"):
                y = np.convolve(y, np.ones(smooth) / smooth, mode="valid")
                x = x[smooth - 1 :]
            ax.plot(x, y, label=label)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("decisions [millions]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    return save_figure(fig, out, dpi=110)
