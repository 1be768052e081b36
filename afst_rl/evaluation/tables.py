"""Result tables in the layout of the paper's Table II / III, as CSV rows and Markdown."""

from __future__ import annotations

import csv
import math
from pathlib import Path

COLUMNS = (
    "method",
    "scenario",
    "episodes",
    "success_rate",
    "reach_time",
    "trajectory_length",
    "decisions",
    "planning_time",
    "collision_rate",
    "timeout_rate",
)
METRICS = (
    ("success_rate", "Success rate (SR)", "{:.3f}"),
    ("reach_time", "Reach time (RT) [s]", "{:.1f}"),
    ("trajectory_length", "Trajectory length [m]", "{:.1f}"),
    ("decisions", "Decisions", "{:.1f}"),
    ("planning_time", "Planning time [ms/episode]", "{:.2f}"),
    ("collision_rate", "Collision rate", "{:.3f}"),
    ("timeout_rate", "Timeout rate", "{:.3f}"),
)


def write_csv(rows: list[dict], path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in COLUMNS})
    return path


def _fmt(value: float, fmt: str) -> str:
    return (
        "/"
        if value is None or (isinstance(value, float) and math.isnan(value))
        else fmt.format(value)
    )


def markdown_table(rows: list[dict]) -> str:
    """Metric x method rows, scenario columns, plus an average column (Table II layout).

    The average is '/' when a method has no success in some scenario (as in the paper).
    """
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    by = {(r["method"], r["scenario"]): r for r in rows}
    head = "| Metric | Method | " + " | ".join(s.capitalize() for s in scenarios) + " | Average |"
    lines = [head, "|" + "---|" * (len(scenarios) + 3)]
    for key, label, fmt in METRICS:
        for i, m in enumerate(methods):
            vals = [by[(m, s)][key] if (m, s) in by else float("nan") for s in scenarios]
            scale = 1000.0 if key == "planning_time" else 1.0
            vals = [v * scale for v in vals]
            avg = float("nan") if any(math.isnan(v) for v in vals) else sum(vals) / len(vals)
            cells = [_fmt(v, fmt) for v in vals] + [_fmt(avg, fmt)]
            lines.append(f"| {label if i == 0 else ''} | {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
