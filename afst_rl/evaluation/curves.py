"""Training curves from a run's CSV logs (torchrl CSVLogger: logs/train/scalars/<name>.csv)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from afst_rl.figures import pyplot, save_figure

CURVES = (
    ("success_rate", "training success rate"),
    ("val_success_rate", "validation success rate (100 fixed sparse episodes)"),
    ("episode_return", "episode return"),
    ("mean_duration", "mean action duration tau [s]"),
)


def read_scalar(run_dir: str | Path, name: str) -> np.ndarray:
    """[K, 2] (decisions, value) of one logged scalar; empty if it was never logged."""
    path = Path(run_dir) / "logs" / "train" / "scalars" / f"{name}.csv"
    if not path.is_file():
        return np.zeros((0, 2))
    data = np.loadtxt(path, delimiter=",", ndmin=2)
    return data[:, :2]


def plot_training_curves(run_dirs: dict[str, str | Path], out: str | Path, smooth: int = 5) -> Path:
    """Plot the CURVES of one or more runs (label -> run_dir) into a PNG."""
    plt = pyplot()

    fig, axes = plt.subplots(1, len(CURVES), figsize=(4.2 * len(CURVES), 3.4))
    for ax, (name, title) in zip(axes, CURVES, strict=True):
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
