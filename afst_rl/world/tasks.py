"""Navigation tasks from a CSV file: one (start pose, goal) per row, for ``scenario=from_map``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

TASK_COLUMNS = ("x", "y", "yaw", "goal_x", "goal_y")  # [m, m, rad, m, m], world frame


def load_tasks(path) -> np.ndarray:
    """CSV with a header naming the columns x, y, yaw, goal_x, goal_y (any order, others
    ignored) and one task per row -> float [K, 5] in that column order.

    Every problem is a ValueError naming the file, the row (its line number in the file) and
    the column: a missing file, no header or a header without a needed column, no task rows, a
    missing, empty, non-numeric or non-finite (nan, inf) value.
    """
    import csv

    path = Path(str(path))
    if not path.is_file():
        raise ValueError(f"tasks file not found: '{path}'")
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        rows = [(reader.line_num, row) for row in reader if any(cell.strip() for cell in row)]
    header = [h.strip() for h in header or []]
    missing = [c for c in TASK_COLUMNS if c not in header]
    if missing:
        raise ValueError(
            f"tasks file '{path}': the first line must be a header naming the columns "
            f"{list(TASK_COLUMNS)}; it lacks {missing} (got {header})"
        )
    if not rows:
        raise ValueError(f"tasks file '{path}' has a header but no task rows")
    index = {c: header.index(c) for c in TASK_COLUMNS}
    tasks = np.empty((len(rows), len(TASK_COLUMNS)))
    for i, (line, row) in enumerate(rows):
        for j, column in enumerate(TASK_COLUMNS):
            where = f"tasks file '{path}', row {i + 1} (line {line}), column '{column}'"
            cell = row[index[column]].strip() if index[column] < len(row) else ""
            if not cell:
                raise ValueError(f"{where}: missing value")
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(f"{where}: {cell!r} is not a number") from None
            if not np.isfinite(value):
                raise ValueError(f"{where}: {cell!r} is not a finite number")
            tasks[i, j] = value
    return tasks
