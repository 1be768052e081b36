"""Experiment loggers: torchrl's CSV logger by default, TensorBoard optionally.

Both write under ``run_dir/logs/train``: one ``scalars/<name>.csv`` of ``step,value`` lines per
scalar, or TensorBoard event files. A resumed run first rewinds them to its checkpoint's step
(:func:`rewind_logs`), so a step logged after the last checkpoint of the interrupted run is not
logged twice.
"""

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


def rewind_logs(run_dir: str | Path, step: int) -> None:
    """Forget the scalars logged after ``step`` under ``run_dir/logs`` (a resumed run's start).

    CSV files keep their lines with a step <= ``step`` (a line cut short by a kill goes too).
    TensorBoard event files cannot be edited: a marker event (``purge_step=step + 1``) makes
    TensorBoard drop the events after ``step`` written before it.
    """
    from afst_rl.checkpoint import write_text_atomic

    logs = Path(run_dir) / "logs"
    for path in logs.glob("*/scalars/*.csv"):
        lines = path.read_text().splitlines(keepends=True)
        kept = [line for line in lines if _csv_step(line) is not None and _csv_step(line) <= step]
        if kept != lines:
            write_text_atomic(path, "".join(kept))
    for folder in sorted({p.parent for p in logs.glob("*/events.out.tfevents.*")}):
        from torch.utils.tensorboard import SummaryWriter

        SummaryWriter(log_dir=str(folder), purge_step=step + 1).close()


def read_scalar_csv(path: str | Path) -> list[tuple[int, float]]:
    """The (step, value) rows of a CSV scalar log, in file order; lines that are not a whole
    ``step,value`` row (the last one, cut short by a kill) are skipped, as a resume does."""
    rows = []
    for line in Path(path).read_text().splitlines(keepends=True):
        step = _csv_step(line)
        if step is not None:
            rows.append((step, float(line.rstrip("\n").split(",")[1])))
    return rows


def _csv_step(line: str) -> int | None:
    """The step of a whole ``step,value`` line, else None."""
    parts = line.rstrip("\n").split(",")
    if not line.endswith("\n") or len(parts) != 2:
        return None
    try:
        float(parts[1])
        step = float(parts[0])  # "4096", or "4.096e+03" as numpy writes it
    except ValueError:
        return None
    return int(step) if step.is_integer() else None
