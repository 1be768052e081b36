"""The reproduction's results (issue 10): each training job's test rows, read from its folder's
cached evaluation, and Tables II / III and the τ_TP sweep as the mean over the seeds of each row
label, beside the paper's printed numbers.

``experiments/reproduce.py`` is the driver: it lists the sweeps' jobs, evaluates the checkpoints
that have no fresh cache, ships runs and plots the curves. Everything it aggregates is here, pure
given the job folders; the paper's claims on these tables are in
:mod:`afst_rl.evaluation.claims`.

The tables have the paper's five scenarios and, after hybrid, ``spiral_narrow``: the narrow
spiral (0.75 m corridors) that the first reproduction was evaluated on, not the paper's, kept
in every table and in no average and no claim (issue 23). A job's evaluation is cached per
scenario: a cache that lacks a scenario is completed by evaluating that scenario alone.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from afst_rl.checkpoint import load_checkpoint, write_text_atomic
from afst_rl.episodes import TEST_SEED  # re-exported: experiments/reproduce.py
from afst_rl.evaluation.policies import policy_name
from afst_rl.evaluation.tables import (
    COLUMNS,
    METRICS,
    markdown_table,
    mean_over_seeds,
    parse_row,
    write_csv,
)
from afst_rl.training.run import flat_settings, stop_reason
from afst_rl.training.train import config_from_dict

# The paper's spiral, rebuilt by the authors' conventions in issue 23 (1.3 m corridors, 0.3 m
# walls, a cup around the start): what the claims and the averages take.
SPIRAL = "spiral"
# The paper's five scenarios, in its column order; every method trains on sparse only. The
# averages and the claims are over these.
SCENARIOS = ("sparse", "dense", SPIRAL, "zigzag", "hybrid")
UNSEEN = SCENARIOS[1:]
# Not the paper's: the spiral of the first reproduction (0.75 m corridors, 0.25 m walls), whose
# episodes are those ``spiral`` had before issue 23. Every table shows it after hybrid.
NARROW = "spiral_narrow"
# What every run is evaluated on, and the tables' columns, in this order.
EVALUATED = (*SCENARIOS, NARROW)
PAPER_FOOTNOTE = (
    f"The paper has no `{NARROW}` (/). The average is over its five scenarios, recomputed from "
    "the printed, rounded values.\n"
)
HEADERS = {NARROW: "Spiral_narrow (not the paper's)"}  # the tables' column titles
FOOTNOTE = (
    f"`{NARROW}` is not the paper's: it is the narrow spiral of the first reproduction (0.75 m "
    f"corridors, 0.25 m walls). `{SPIRAL}` is the paper's spiral, rebuilt by the authors' "
    "conventions (issue 23: 1.3 m corridors, 0.3 m walls, a cup around the start). The average "
    f"is over the paper's five scenarios, with the rebuilt `{SPIRAL}`, and never includes "
    f"`{NARROW}`; it is / while one of the five has no value.\n"
)
TABLE_COLUMNS = (*COLUMNS, "seeds", "success_rate_min", "success_rate_max")

# The row labels of the three tables.
ABLATIONS = {"elu": "-ELU", "tp": "-2D-to-3D", "egae": "-EGAE", "smdp": "-SMDP"}
TAUS = (0.1, 0.2, 0.4, 0.8)  # [s]; 0.4 is AFST's own (its seed 0)
TABLE2 = ("DWA", "CAMDRL", "GO-DWA", "SDDQN", "AFST")
TABLE3 = (*ABLATIONS.values(), "AFST")


def tau_label(tau: float) -> str:
    """The τ_TP sweep's row label of ``tau`` [s], e.g. "τ_TP=0.4 s"."""
    return f"τ_TP={tau} s"


SWEEP = tuple(tau_label(t) for t in TAUS)

NAN = math.nan
# The paper's numbers (afst-paper.tex). Table II (\label{table2}) and Table III (\label{table3}):
# (success rate, reach time [s]) in sparse, dense, spiral, zigzag, hybrid; "/" there is nan here.
PAPER = {
    "DWA": ((0.616, 0.618, 0.0, 0.0, 0.002), (39.8, 20.4, NAN, NAN, 37.6)),
    "CAMDRL": ((0.782, 0.760, 0.0, 0.0, 0.542), (19.2, 11.2, NAN, NAN, 28.3)),
    "GO-DWA": ((0.886, 0.700, 0.610, 0.082, 0.206), (35.0, 22.5, 31.0, 23.5, 38.0)),
    "SDDQN": ((0.868, 0.854, 0.826, 0.078, 0.624), (26.0, 14.6, 30.9, 127.0, 46.3)),
    "AFST": ((0.946, 0.910, 1.00, 0.904, 0.778), (16.9, 9.61, 23.1, 39.5, 34.2)),
    "-ELU": ((0.936, 0.840, 0.990, 0.532, 0.556), (17.2, 9.03, 27.0, 51.1, 26.1)),
    "-2D-to-3D": ((0.860, 0.850, 0.104, 0.0, 0.588), (17.4, 9.78, 79.4, NAN, 34.4)),
    "-EGAE": ((0.760, 0.646, 0.228, 0.0, 0.436), (17.5, 9.16, 33.4, NAN, 31.2)),
    "-SMDP": ((0.944, 0.906, 1.00, 0.804, 0.686), (17.0, 11.0, 23.7, 37.5, 27.9)),
}
# Table IV (\label{table4}, real robot, 10 runs per scenario): planning time per episode in
# Scatter1 and Scatter2 (the paper gives no unit); it reports no decision counts.
PAPER_PLANNING = {"CAMDRL": (9.16, 10.42), "AFST": (0.62, 1.98)}


# ------------------------------------------------------------------------------ jobs
@dataclass(frozen=True)
class Job:
    """A training job: its folder (Hydra's override_dirname under the sweep dir), the table rows
    it gives, its seed, the sweep command that trains it, config.json entries it must have and
    the published copy of its best.pt, if any (``shipped``, e.g. checkpoints/camdrl.pt, relative
    to the working directory: what evaluates a shipped run, which has no best.pt, on a scenario
    its cache lacks)."""

    folder: str
    labels: tuple[str, ...]
    seed: int
    command: str
    expect: tuple[tuple[str, object], ...]
    shipped: Path | None = None


@dataclass(frozen=True)
class Budget:
    """When a test episode times out: after ``max_decisions`` decisions (None: afst-eval's
    default, 200 in Mode1) or ``max_sim_time`` seconds of simulated time (None: never)."""

    max_decisions: int | None = None
    max_sim_time: float | None = None

    @property
    def overrides(self) -> list[str]:
        """afst-eval overrides that set this budget."""
        return [
            f"{key}={value}"
            for key, value in (
                ("max_decisions", self.max_decisions),
                ("max_sim_time", self.max_sim_time),
            )
            if value is not None
        ]

    @property
    def _seconds(self) -> str:
        """max_sim_time with every digit (repr), so that two budgets never share a cache."""
        return repr(float(self.max_sim_time)).removesuffix(".0")

    @property
    def tag(self) -> str:
        """ "" for the default budget, else e.g. ".d2000-t150" (evaluation caches are named by it)."""
        parts = [f"d{self.max_decisions}"] if self.max_decisions is not None else []
        if self.max_sim_time is not None:
            parts.append(f"t{self._seconds}")
        return "." + "-".join(parts) if parts else ""

    def describe(self) -> str:
        decisions = "200" if self.max_decisions is None else f"{self.max_decisions}"
        time = "" if self.max_sim_time is None else f" or {self._seconds} s of simulated time"
        return f"an episode times out after {decisions} decisions{time}"


# ------------------------------------------------------------------------------ evaluations
# (method, checkpoint, scenarios) -> its test rows on those scenarios; the driver's afst-eval call
Evaluate = Callable[[str, Path | None, Sequence[str]], list[dict]]


def evaluated_after(evaluation: Path, checkpoint: Path | None) -> bool:
    """Whether ``evaluation`` is at least as new as ``checkpoint`` (always, without one): an
    older one evaluated a checkpoint since replaced."""
    if checkpoint is None or not checkpoint.is_file():
        return True
    return evaluation.stat().st_mtime >= checkpoint.stat().st_mtime


def _read_cache(cache: Path) -> tuple[list[str], str, list[tuple[dict, str]]]:
    """``cache``'s column names, its header line and each row (as :func:`read_csv` reads it)
    beside its own line, line end included."""
    with cache.open(newline="") as f:
        lines = [line for line in f.read().splitlines(keepends=True) if line.strip()]
    if not lines:
        return [], "", []
    names = next(csv.reader(lines[:1]))
    rows = [
        (parse_row(dict(zip(names, next(csv.reader([line])), strict=True))), line)
        for line in lines[1:]
    ]
    return names, lines[0], rows


def _csv_line(values: Sequence) -> str:
    """One CSV line of ``values`` as the csv module (and so :func:`write_csv`) writes it,
    without its line end."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="").writerow(values)
    return buffer.getvalue()


def cached_rows(
    cache: Path,
    checkpoint: Path | None,
    episodes: int,
    evaluate: Callable[[Sequence[str]], list[dict]] | None = None,
) -> list[dict] | None:
    """A checkpoint's rows on :data:`EVALUATED`, in that order, cached per scenario in ``cache``.

    A cached row counts when it has ``episodes`` episodes and ``cache`` is at least as new as
    ``checkpoint`` (an older cache evaluated a checkpoint since replaced: none of it counts).
    ``evaluate(scenarios)`` is called with the scenarios that have no row that counts, and only
    those; their rows are appended to ``cache``, whose rows that count stay byte for byte (those
    that do not are dropped from it). Without ``evaluate``, or with a ``checkpoint`` that does
    not exist (``checkpoint`` None, as for DWA, is evaluated without one), the rows that count
    alone, which may lack scenarios; None when not one counts.
    """
    header, kept, rows = ",".join(COLUMNS) + "\r\n", [], {}
    if cache.is_file():
        names, line, cached = _read_cache(cache)
        if names == list(COLUMNS) and evaluated_after(cache, checkpoint):
            header = line
            for row, text in cached:
                scenario = row["scenario"]
                if scenario in EVALUATED and scenario not in rows and row["episodes"] == episodes:
                    rows[scenario] = row
                    kept.append(text)
    missing = [s for s in EVALUATED if s not in rows]
    if missing and evaluate is not None and (checkpoint is None or checkpoint.is_file()):
        new = evaluate(missing)
        if sorted(r["scenario"] for r in new) != sorted(missing):
            raise ValueError(
                f"asked to evaluate {missing}, the evaluation gave {[r['scenario'] for r in new]}"
            )
        text = "".join(_csv_line([r[k] for k in COLUMNS]) + "\r\n" for r in new)
        cache.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(cache, header + "".join(kept) + text)
        rows |= {r["scenario"]: parse_row(r) for r in csv.DictReader(io.StringIO(header + text))}
    out = [rows[s] for s in EVALUATED if s in rows]
    return out or None


def relabel_narrow(cache: Path) -> int:
    """Rename the scenario of ``cache``'s spiral rows to ``spiral_narrow`` in place, when it was
    written before issue 23 rebuilt the spiral (it has no spiral_narrow row yet; so a second
    call, or one on a cache made since, changes nothing). Only that field changes: every other
    byte of the file and its modification time stay (a best.pt does not become newer than its
    evaluation). Returns the number of rows renamed."""
    names, header, rows = _read_cache(cache)
    if "scenario" not in names or any(row["scenario"] == NARROW for row, _ in rows):
        return 0
    column, lines, renamed = names.index("scenario"), [header], 0
    for row, line in rows:
        if row["scenario"] == SPIRAL:
            body = line.rstrip("\r\n")
            fields = next(csv.reader([body]))
            if _csv_line(fields) != body:
                raise ValueError(f"{cache}: cannot rewrite the line {body!r} byte for byte")
            fields[column] = NARROW
            line = _csv_line(fields) + line[len(body) :]
            renamed += 1
        lines.append(line)
    if renamed:
        stat = cache.stat()
        write_text_atomic(cache, "".join(lines))
        os.utime(cache, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    return renamed


def job_counters(folder: Path) -> dict:
    """{"last": ..., "best": ...}: the counters of the job's last.pt and best.pt, or (a shipped
    run, without checkpoints) those in its counters.json; {} when neither."""
    out = {}
    for name in ("last", "best"):
        if (folder / f"{name}.pt").is_file():
            out[name] = load_checkpoint(folder / f"{name}.pt")["counters"]
    if not out and (folder / "counters.json").is_file():
        out = json.loads((folder / "counters.json").read_text())
    return out


@dataclass(eq=False)  # compared (and hashed) by identity: AFST seed 0 is also the 0.4 s row
class Result:
    """A job's test rows (None: missing) and a one-line account of its training."""

    job: Job
    rows: list[dict] | None
    status: str
    unfinished: bool = False

    @property
    def in_tables(self) -> bool:
        """Evaluated and finished: what the means, the claims and the curves take."""
        return self.rows is not None and not self.unfinished


def _shipped_checkpoint(job: Job, best: dict | None) -> tuple[Path | None, str]:
    """``job.shipped`` when it is the job's best.pt (the same counters as its folder's best),
    else None; and what to say about it."""
    if job.shipped is None or not job.shipped.is_file():
        return None, ""
    if best is None or load_checkpoint(job.shipped)["counters"] != best:
        return None, f"; {job.shipped} is not its best.pt (other counters), not used"
    return job.shipped, f"; best.pt shipped as {job.shipped}"


def load_job(
    job: Job,
    runs: Path,
    episodes: int,
    budget: Budget = Budget(),
    evaluate: Evaluate | None = None,
) -> Result:
    """A job's result: its folder's evaluation under ``budget`` (:func:`cached_rows` of best.pt,
    cached as eval<tag>.csv; ``evaluate`` makes the scenarios the cache lacks, None reads caches
    only) and training state; a ValueError when the folder's config.json is not the job's. A
    folder without best.pt (a shipped run) is evaluated with ``job.shipped`` when that is its
    best.pt, else only read."""
    folder = runs / job.folder
    if not (folder / "config.json").is_file():
        return Result(job, None, f"missing (not trained; `{job.command}`)")
    config = json.loads((folder / "config.json").read_text())
    flat = flat_settings(config)
    for key, value in job.expect:
        if flat.get(key) != value:
            raise ValueError(
                f"{folder}/config.json has {key}={flat.get(key)!r}, but this job needs {value!r}"
            )
    name = policy_name(config["method"], config["ablation"])
    counters = job_counters(folder)
    last, best = counters.get("last"), counters.get("best")
    state, unfinished = "training state unknown", False
    if not counters and not (folder / "best.pt").is_file():
        state, unfinished = "started, no checkpoint yet", True
    if last:
        reason = stop_reason(config_from_dict(config), last)
        unfinished = reason is None
        state = (
            f"unfinished, {last['frames']} of {config['total_frames']} decisions"
            if unfinished
            else f"finished ({reason}) after {last['wall_time'] / 3600:.1f} h"
        )
    if best:
        state += (
            f"; best.pt at {best['frames']} decisions (validation SR {best['best_success']:.2f})"
        )
    cache = folder / f"eval{budget.tag}.csv"
    # a run still training is not evaluated (its best.pt will change), only read when cached
    checkpoint, policy = folder / "best.pt", folder / "best.pt"
    if not checkpoint.is_file():
        # cached_rows compares a cache's age with best.pt's; a shipped copy's age says nothing
        # (git sets it), its counters say which checkpoint it is
        shipped, note = _shipped_checkpoint(job, best)
        if shipped is not None:
            checkpoint, policy = None, shipped
        state += note
    fresh = (
        None
        if evaluate is None or unfinished
        else lambda scenarios: evaluate(name, policy, scenarios)
    )
    rows = cached_rows(cache, checkpoint, episodes, fresh)
    if rows is None:
        if unfinished:
            return Result(job, None, f"{state}; not evaluated until it finishes", True)
        return Result(job, None, f"missing (no best.pt or {cache.name} of {episodes} episodes)")
    have = {r["scenario"]: r["success_rate"] for r in rows}
    if all(s in have for s in SCENARIOS):
        state += f"; average test SR {sum(have[s] for s in SCENARIOS) / len(SCENARIOS):.3f}"
    if gaps := [s for s in EVALUATED if s not in have]:
        state += f"; not evaluated on {', '.join(gaps)}"
    return Result(job, rows, state, unfinished)


# ------------------------------------------------------------------------------ tables
def table_of(rows: list[dict]) -> dict[str, dict[str, dict]]:
    """Rows -> {method: {scenario: row}}."""
    out: dict[str, dict[str, dict]] = {}
    for r in rows:
        out.setdefault(r["method"], {})[r["scenario"]] = r
    return out


def paper_rows(labels: Sequence[str], scenarios: Sequence[str] = SCENARIOS) -> list[dict]:
    """The paper's SR and RT of ``labels`` (keys of :data:`PAPER`) in ``scenarios`` as table
    rows; nan in a scenario that is not the paper's (``spiral_narrow``)."""
    rows = []
    for label in labels:
        sr, rt = PAPER[label]
        for scenario in scenarios:
            i = SCENARIOS.index(scenario) if scenario in SCENARIOS else None
            rows.append(
                {
                    "method": label,
                    "scenario": scenario,
                    "success_rate": NAN if i is None else sr[i],
                    "reach_time": NAN if i is None else rt[i],
                }
            )
    return rows


def aggregate(labels: Sequence[str], results: Mapping[str, list[Result]]) -> list[dict]:
    """For each label and each scenario of :data:`EVALUATED` (in that order) that at least one
    of its evaluated, finished seeds has: the mean over those seeds (a run still training is
    left out: its early best.pt would move the mean). A seed not evaluated on a scenario is
    left out of that scenario's cell only; ``seeds`` counts a cell's seeds."""
    rows = []
    for label in labels:
        seeds = [res.rows for res in results.get(label, []) if res.in_tables]
        for scenario in EVALUATED:
            cell = [
                [{**r, "method": label}]
                for rows_ in seeds
                for r in rows_
                if r["scenario"] == scenario
            ]
            if cell:
                rows += mean_over_seeds(cell)
    return rows


def runs_lacking(labels: Sequence[str], results: Mapping[str, list[Result]]) -> list[str]:
    """ "<label> seed <seed> (<scenarios>)" for each evaluated, finished run of ``labels`` that
    has no row of some scenarios of :data:`EVALUATED` (left out of those cells)."""
    out = []
    for label in labels:
        for res in results.get(label, []):
            if res.in_tables:
                have = {r["scenario"] for r in res.rows}
                if gaps := [s for s in EVALUATED if s not in have]:
                    out.append(f"{label} seed {res.job.seed} ({', '.join(gaps)})")
    return out


def scenario_table(
    rows: list[dict], metrics: Sequence[tuple] = METRICS, footnote: str = FOOTNOTE
) -> str:
    """:func:`~afst_rl.evaluation.tables.markdown_table` of ``rows`` with the average over the
    paper's five scenarios, ``spiral_narrow``'s column marked, and ``footnote`` under it."""
    table = markdown_table(rows, metrics, average_over=SCENARIOS, headers=HEADERS)
    return table + "\n" + footnote


def table_markdown(
    title: str,
    labels: Sequence[str],
    results: Mapping[str, list[Result]],
    rows: list[dict],
    command: str,
    paper: str,
    budget: Budget = Budget(),
) -> str:
    """The Markdown page of a table: ``rows`` (:func:`aggregate` of ``labels``), the missing and
    unfinished runs, the ``paper`` section and every job's state; ``command`` made it."""
    jobs = [(label, res) for label in labels for res in results.get(label, [])]
    missing = [
        f"{label} seed {res.job.seed}"
        for label, res in jobs
        if res.rows is None and not res.unfinished
    ]
    unfinished = [f"{label} seed {res.job.seed}" for label, res in jobs if res.unfinished]
    gaps = runs_lacking(labels, results)
    parts = [
        f"# {title}\n",
        f"Made by `{command}`. Test episodes: seed {TEST_SEED}, Mode1, deterministic policy "
        "mean, the best-validation checkpoint (best.pt) of each run; mean over seeds, SR with "
        "its min-max over seeds in parentheses. Reach time, trajectory length and decisions are "
        f"over successful episodes, planning time (wall clock in the policy) over all; "
        f"{budget.describe()}.\n",
    ]
    if missing:
        parts.append(f"**Missing runs (not in the table):** {', '.join(missing)}.\n")
    if unfinished:
        parts.append(f"**Unfinished runs (not in the table):** {', '.join(unfinished)}.\n")
    if gaps:
        parts.append(
            "**Runs not evaluated on every scenario (each left out of those cells, whose mean "
            f"is over fewer seeds):** {', '.join(gaps)}.\n"
        )
    parts.append(scenario_table(rows) if rows else "(no runs evaluated yet)\n")
    runs = [
        f"- {label}"
        + (f", seed {res.job.seed} (`{res.job.folder}`)" if res.job.folder else "")
        + f": {res.status}"
        for label, res in jobs
    ]
    parts += [paper, "## Runs\n\n" + "\n".join(runs) + "\n"]
    return "\n".join(parts)


def write_table(
    name: str,
    title: str,
    labels: Sequence[str],
    results: Mapping[str, list[Result]],
    out: Path,
    command: str,
    paper: str,
    budget: Budget = Budget(),
) -> list[dict]:
    """<out>/<name>.md and .csv of ``labels`` (mean over the evaluated, finished seeds, SR
    min-max), the paper's numbers and every job's state (missing and unfinished ones named);
    returns the rows."""
    rows = aggregate(labels, results)
    write_csv(rows, out / f"{name}.csv", TABLE_COLUMNS)
    md = table_markdown(title, labels, results, rows, command, paper, budget)
    (out / f"{name}.md").write_text(md)
    return rows


def paper_section(labels: Sequence[str]) -> str:
    """The paper's SR and RT of ``labels``, in the same layout."""
    return "## The paper's numbers\n\n" + scenario_table(
        paper_rows(labels, EVALUATED), METRICS[:2], PAPER_FOOTNOTE
    )


SWEEP_PAPER = (
    "## The paper's numbers\n\nNone: its Sec. V-A says almost every value of τ_TP gives a "
    "similar success rate; appendix E (a separate PDF) shows the learning curves. "
    "τ_TP = 0.4 s is AFST seed 0.\n"
)
