"""Experiment loggers: torchrl's CSV logger by default, TensorBoard optionally."""

from __future__ import annotations

from pathlib import Path

LOGGERS = ("csv", "tensorboard")


def make_logger(kind: str, run_dir: str | Path):
    """A torchrl logger writing under ``run_dir/logs``."""
    from torchrl.record.loggers import CSVLogger

    run_dir = Path(run_dir)
    if kind == "csv":
        return CSVLogger(exp_name="train", log_dir=str(run_dir / "logs"))
    if kind == "tensorboard":
        try:
            from torchrl.record.loggers import TensorboardLogger
        except ImportError as err:  # pragma: no cover
            raise ImportError("logger=tensorboard needs: pip install -e '.[tensorboard]'") from err
        return TensorboardLogger(exp_name="train", log_dir=str(run_dir / "logs"))
    raise ValueError(f"logger must be one of {LOGGERS}, got {kind!r}")
