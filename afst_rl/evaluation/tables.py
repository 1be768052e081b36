"""Result tables in the layout of the paper's Table II / III, as CSV rows and Markdown, and the
mean over seeds of a method's rows (with the spread of chosen metrics)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from afst_rl.checkpoint import write_text_atomic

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
# columns of an evaluation with moving people (an env's crowd) only, so that every crowd-free
# table keeps Table II's columns: the fraction of episodes that ended by contact with a person
# (those are counted in collision_rate too). A crowd-free row beside a crowded one has none.
CROWD_COLUMNS = ("people_collision_rate",)
CROWD_METRICS = (("people_collision_rate", "Collision rate with people", "{:.3f}"),)


def with_crowd(
    rows: list[dict], columns: Sequence[str] = COLUMNS, metrics: Sequence[tuple] = METRICS
) -> tuple[tuple[str, ...], tuple[tuple, ...]]:
    """``columns`` and ``metrics`` of a table of ``rows``, with :data:`CROWD_COLUMNS` and
    :data:`CROWD_METRICS` after the collision rate when some row has them (else unchanged)."""
    columns, metrics = tuple(columns), tuple(metrics)
    if not any(k in r for r in rows for k in CROWD_COLUMNS):
        return columns, metrics

    def insert(items: tuple, extra: tuple, names: list[str]) -> tuple:
        at = names.index("collision_rate") + 1 if "collision_rate" in names else len(items)
        return items[:at] + extra + items[at:]

    return (
        insert(columns, CROWD_COLUMNS, list(columns)),
        insert(metrics, CROWD_METRICS, [m[0] for m in metrics]),
    )


def _value(row: dict, key: str):
    """``row[key]``; nan for an optional column the row has not (a crowd-free row's
    people_collision_rate)."""
    return row.get(key, float("nan")) if key in CROWD_COLUMNS else row[key]


def write_csv(rows: list[dict], path: str | Path, columns: Sequence[str] = COLUMNS) -> Path:
    """Write the ``columns`` of ``rows`` (default :data:`COLUMNS`) to a CSV file, atomically
    (:func:`~afst_rl.checkpoint.write_text_atomic`: a kill never leaves one cut short)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, fieldnames=list(columns))
    w.writeheader()
    for r in rows:
        w.writerow({k: _value(r, k) for k in columns})
    return write_text_atomic(path, text.getvalue())


def parse_row(row: dict[str, str]) -> dict:
    """A CSV row as text -> method and scenario as text, every other column a float ("nan" for
    a metric without a value)."""
    return {k: v if k in ("method", "scenario") else float(v) for k, v in row.items()}


def read_csv(path: str | Path) -> list[dict]:
    """Rows of a CSV that :func:`write_csv` wrote, each as :func:`parse_row` reads it."""
    with Path(path).open(newline="") as f:
        return [parse_row(row) for row in csv.DictReader(f)]


def mean_over_seeds(runs: Sequence[list[dict]], spread: Sequence[str] = ("success_rate",)):
    """One method's rows of several seeds (one list of rows per seed) -> one row per scenario.

    Each metric of :data:`COLUMNS` (and of :data:`CROWD_COLUMNS` that a seed's row has) is the
    mean over the seeds that have a value for it (a seed without a success has no reach time;
    nan when no seed has one), ``seeds`` is the number of seeds, and each metric of ``spread``
    gains ``<metric>_min`` and ``<metric>_max`` over seeds. Every seed must have the same
    scenarios; the method is the first seed's.
    """
    if not runs:
        raise ValueError("mean_over_seeds needs the rows of at least one seed")
    scenarios = [r["scenario"] for r in runs[0]]
    by_seed = [{r["scenario"]: r for r in rows} for rows in runs]
    for i, rows in enumerate(by_seed):
        if sorted(rows) != sorted(scenarios):
            raise ValueError(
                f"seed {i} has the scenarios {sorted(rows)}, seed 0 has {sorted(scenarios)}"
            )
    out = []
    for scenario in scenarios:
        seeds = [rows[scenario] for rows in by_seed]
        row = {"method": runs[0][0]["method"], "scenario": scenario, "seeds": len(seeds)}
        optional = tuple(k for k in CROWD_COLUMNS if any(k in r for r in seeds))
        for key in COLUMNS[2:] + optional:
            values = [float(_value(r, key)) for r in seeds]
            values = [x for x in values if not math.isnan(x)]
            row[key] = sum(values) / len(values) if values else float("nan")
            if key in spread:
                row[f"{key}_min"] = min(values, default=float("nan"))
                row[f"{key}_max"] = max(values, default=float("nan"))
        out.append(row)
    return out


def _fmt(value: float, fmt: str) -> str:
    return (
        "/"
        if value is None or (isinstance(value, float) and math.isnan(value))
        else fmt.format(value)
    )


def paper_average(rows: list[dict]) -> list[str] | None:
    """The scenarios of ``rows`` an average column takes: those of the paper's five among them
    (``spiral_narrow`` and our other scenarios stay beside them, out of the average), or None
    (every column) when none of the five is there."""
    from afst_rl.world import PAPER_SCENARIOS

    present = {r["scenario"] for r in rows}
    return [s for s in PAPER_SCENARIOS if s in present] or None


def average_note(rows: list[dict]) -> str:
    """A line under a table that holds other scenarios beside the paper's (empty if none)."""
    averaged = paper_average(rows)
    others = sorted({r["scenario"] for r in rows} - set(averaged or ()))
    if not averaged or not others:
        return ""
    narrow = (
        " spiral_narrow is the narrow spiral of the first reproduction (0.75 m corridors), not "
        "the paper's."
        if "spiral_narrow" in others
        else ""
    )
    return f"\nThe average is over {', '.join(averaged)}; {', '.join(others)} beside it.{narrow}\n"


def markdown_table(
    rows: list[dict],
    metrics: Sequence[tuple] = METRICS,
    average_over: Sequence[str] | None = None,
    headers: Mapping[str, str] | None = None,
) -> str:
    """Metric x method rows, scenario columns, plus an average column (Table II layout).

    The average is '/' when a method has no success in some scenario (as in the paper). A row of
    several seeds (:func:`mean_over_seeds`) shows its mean with the min-max over seeds of each
    metric that has them, "0.946 (0.930-0.962)". ``metrics`` picks and orders the rows of
    :data:`METRICS`. ``average_over`` names the scenarios the average takes (default: every
    column; one without a value for a method makes its average '/'), ``headers`` a column's
    title (default: the scenario's name, capitalised).
    """
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    by = {(r["method"], r["scenario"]): r for r in rows}
    averaged = scenarios if average_over is None else list(average_over)
    needed = {*scenarios, *averaged}
    titles = [(headers or {}).get(s, s.capitalize()) for s in scenarios]
    head = "| Metric | Method | " + " | ".join(titles) + " | Average |"
    lines = [head, "|" + "---|" * (len(scenarios) + 3)]
    for key, label, fmt in metrics:
        scale = 1000.0 if key == "planning_time" else 1.0
        for i, m in enumerate(methods):
            value = {
                s: _value(by[(m, s)], key) * scale if (m, s) in by else math.nan for s in needed
            }
            vals = [value[s] for s in scenarios]
            avg = (
                math.nan
                if not averaged or any(math.isnan(value[s]) for s in averaged)
                else sum(value[s] for s in averaged) / len(averaged)
            )
            cells = [_fmt(v, fmt) for v in vals] + [_fmt(avg, fmt)]
            for j, s in enumerate(scenarios):
                r = by.get((m, s), {})
                if r.get("seeds", 1) > 1 and f"{key}_min" in r and not math.isnan(vals[j]):
                    low, high = (_fmt(r[f"{key}_{e}"] * scale, fmt) for e in ("min", "max"))
                    cells[j] += f" ({low}-{high})"
            lines.append(f"| {label if i == 0 else ''} | {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
