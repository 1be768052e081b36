"""Matplotlib figures written to files: the headless backend and one way to save them."""

from __future__ import annotations

from pathlib import Path


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, out: str | Path, dpi: int = 110, tight: bool = True) -> Path:
    """Lay out ``fig`` (``tight``: matplotlib's tight layout; off for a colorbar shared by
    several axes, which it cannot place), write it to ``out`` (folders created), close it,
    return the path."""
    if tight:
        fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    pyplot().close(fig)
    return out
