"""Issue 10: Tables II and III, the tau_TP sweep, the learning curves and the paper's claims
C1-C6, from the training jobs of conf/experiment/reproduce.yaml (every method trained on sparse
with the same budget; the jobs and the sweeps that train them are listed in :func:`sweep_jobs`).

    .venv/bin/python experiments/reproduce.py                  # the runs in multirun/reproduce
    .venv/bin/python experiments/reproduce.py --ship           # also copy each job's config,
                                                               #   evaluation and logs to
                                                               #   results/reproduce/runs/
    .venv/bin/python experiments/reproduce.py --runs results/reproduce/runs   # shipped runs
    .venv/bin/python experiments/reproduce.py --max-decisions 2000 --max-sim-time 150 --out X
                                                               # the same tables with another
                                                               #   time-out, written to X

Each job folder's best.pt (best validation SR) is evaluated on the five scenarios x --episodes
test episodes (seed 100000, Mode1, policy mean) once: the rows are cached as eval.csv in the
folder and evaluated again only when best.pt is newer or the episode count differs. DWA is
evaluated directly (cached as <out>/dwa.eval.csv). Writes to --out: table2.md/.csv,
table3.md/.csv, tau_sweep.md/.csv, curves.png and claims.md, each naming the command that made
it. With --max-decisions / --max-sim-time the test episodes get another time-out, and the
evaluations are cached as eval.<budget>.csv (e.g. eval.d2000-t150.csv) beside the default's.
A job with neither best.pt nor a cached evaluation is listed as missing, with its sweep;
a job whose training has not finished is listed with its progress and left out of the tables'
means, the claims and the curves.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from afst_rl.checkpoint import load_checkpoint
from afst_rl.evaluation.cli import compose_eval, evaluate_method
from afst_rl.evaluation.curves import seed_mean_curve
from afst_rl.evaluation.tables import (
    COLUMNS,
    METRICS,
    markdown_table,
    mean_over_seeds,
    read_csv,
    write_csv,
)
from afst_rl.figures import pyplot, save_figure
from afst_rl.training.run import flat_settings, stop_reason
from afst_rl.training.train import config_from_dict
from afst_rl.world import PAPER_SCENARIOS

SCENARIOS = PAPER_SCENARIOS
UNSEEN = SCENARIOS[1:]  # every method trains on sparse only
TEST_SEED = 100_000
TRAIN = "afst-train -m +experiment=reproduce"
TABLE_COLUMNS = (*COLUMNS, "seeds", "success_rate_min", "success_rate_max")
# the scalars a shipped run keeps of its training log (logs/train/scalars/<name>.csv)
SHIPPED_LOGS = (
    "val_success_rate",
    "val_collision_rate",
    "val_reach_time",
    "wall_time",
    "success_rate",
    "episode_return",
    "mean_duration",
    "decisions_per_s",
)

ABLATIONS = {"elu": "-ELU", "tp": "-2D-to-3D", "egae": "-EGAE", "smdp": "-SMDP"}
TAUS = (0.1, 0.2, 0.4, 0.8)  # [s]; 0.4 is AFST's own (its seed 0)
TABLE2 = ("DWA", "CAMDRL", "GO-DWA", "SDDQN", "AFST")
TABLE3 = (*ABLATIONS.values(), "AFST")


def tau_label(tau: float) -> str:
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

# What the claims' words mean here, in success rate (SR).
NEAR_ZERO = 0.05  # C2: "≈ 0" is SR <= this
FLAT = 0.05  # C4: "flat" is max - min of the average SR over tau_TP 0.2-0.8 <= this
GENERALISES = 0.75  # C6: SR >= this in each unseen scenario (the paper's lowest: 0.778, hybrid)
TARGET_AVERAGE = 0.90  # issue 10's target for AFST's average SR


@dataclass(frozen=True)
class Job:
    """A training job: its folder (Hydra's override_dirname under the sweep dir), the table rows
    it gives, its seed, the sweep command that trains it and config.json entries it must have."""

    folder: str
    labels: tuple[str, ...]
    seed: int
    command: str
    expect: tuple[tuple[str, object], ...]


def sweep_jobs() -> list[Job]:
    """Every job of the five sweeps of conf/experiment/reproduce.yaml."""
    jobs = []
    afst = (("method", "afst"), ("ablation", "none"))
    command = f"{TRAIN} seed=0,1,2"
    for seed in (0, 1, 2):
        labels = ("AFST", tau_label(0.4)) if seed == 0 else ("AFST",)
        expect = (*afst, ("seed", seed), ("action.tau_tp", 0.4))
        jobs.append(Job(f"seed={seed}", labels, seed, command, expect))
    command = f"{TRAIN} ablation={','.join(ABLATIONS)} seed=0,1"
    for ablation, label in ABLATIONS.items():
        for seed in (0, 1):
            expect = (("method", "afst"), ("ablation", ablation), ("seed", seed))
            jobs.append(Job(f"ablation={ablation},seed={seed}", (label,), seed, command, expect))
    command = f"{TRAIN} method=camdrl,sddqn seed=0,1"
    for method, label in (("camdrl", "CAMDRL"), ("sddqn", "SDDQN")):
        for seed in (0, 1):
            expect = (("method", method), ("seed", seed))
            jobs.append(Job(f"method={method},seed={seed}", (label,), seed, command, expect))
    command = f"{TRAIN} method=go_dwa patience=10"
    expect = (("method", "go_dwa"), ("seed", 0), ("patience", 10))
    jobs.append(Job("method=go_dwa,patience=10", ("GO-DWA",), 0, command, expect))
    command = f"{TRAIN} action.tau_tp=0.1,0.2,0.8"
    for tau in (0.1, 0.2, 0.8):
        expect = (*afst, ("seed", 0), ("action.tau_tp", tau))
        jobs.append(Job(f"action.tau_tp={tau}", (tau_label(tau),), 0, command, expect))
    return jobs


# ------------------------------------------------------------------------------ evaluation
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


def evaluate(
    method: str, checkpoint: Path | None, episodes: int, threads: int, budget: Budget = Budget()
) -> list[dict]:
    """Test rows of one policy on the five scenarios (afst-eval's settings, no figures)."""
    overrides = [
        *budget.overrides,
        f"method={method}",
        f"episodes={episodes}",
        f"scenarios=[{','.join(SCENARIOS)}]",
        f"seed={TEST_SEED}",
        f"threads={threads}",
        "figures=0",
    ]
    if checkpoint is not None:
        overrides.append(f"checkpoint='{checkpoint}'")  # job folders hold '=' and ','
    return evaluate_method(compose_eval(overrides))


def _complete(rows: list[dict], episodes: int) -> bool:
    return sorted(r["scenario"] for r in rows) == sorted(SCENARIOS) and all(
        r["episodes"] == episodes for r in rows
    )


def evaluated_after(evaluation: Path, checkpoint: Path | None) -> bool:
    """Whether ``evaluation`` is at least as new as ``checkpoint`` (always, without one): an
    older one evaluated a checkpoint since replaced."""
    if checkpoint is None or not checkpoint.is_file():
        return True
    return evaluation.stat().st_mtime >= checkpoint.stat().st_mtime


def cached_rows(
    cache: Path,
    checkpoint: Path | None,
    method: str,
    episodes: int,
    threads: int,
    budget: Budget = Budget(),
    evaluate_new: bool = True,
):
    """The rows in ``cache`` when they cover the five scenarios with ``episodes`` each and are
    newer than ``checkpoint``; else ``checkpoint`` evaluated (and cached) if ``evaluate_new``.
    None when there is neither (DWA: ``checkpoint`` None is evaluated without one)."""
    if cache.is_file() and evaluated_after(cache, checkpoint):
        rows = read_csv(cache)
        if _complete(rows, episodes):
            return rows
    if not evaluate_new or (checkpoint is not None and not checkpoint.is_file()):
        return None
    rows = evaluate(method, checkpoint, episodes, threads, budget)
    write_csv(rows, cache)
    return rows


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


def load_job(
    job: Job, runs: Path, episodes: int, threads: int, budget: Budget = Budget()
) -> Result:
    """A job's result: its folder's evaluation under ``budget`` (:func:`cached_rows` of best.pt,
    cached as eval<tag>.csv) and training state; a ValueError when the folder's config.json is
    not the job's."""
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
    name = config["method"] + ("" if config["ablation"] == "none" else f"-{config['ablation']}")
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
    rows = cached_rows(
        cache, folder / "best.pt", name, episodes, threads, budget, evaluate_new=not unfinished
    )
    if rows is None:
        if unfinished:
            return Result(job, None, f"{state}; not evaluated until it finishes", True)
        return Result(job, None, f"missing (no best.pt or {cache.name} of {episodes} episodes)")
    average = sum(r["success_rate"] for r in rows) / len(rows)
    return Result(job, rows, f"{state}; average test SR {average:.3f}", unfinished)


# ------------------------------------------------------------------------------ tables
def table_of(rows: list[dict]) -> dict[str, dict[str, dict]]:
    """Rows -> {method: {scenario: row}}."""
    out: dict[str, dict[str, dict]] = {}
    for r in rows:
        out.setdefault(r["method"], {})[r["scenario"]] = r
    return out


def paper_rows(labels) -> list[dict]:
    """The paper's SR and RT of ``labels`` as table rows."""
    rows = []
    for label in labels:
        sr, rt = PAPER[label]
        for i, scenario in enumerate(SCENARIOS):
            rows.append(
                {"method": label, "scenario": scenario, "success_rate": sr[i], "reach_time": rt[i]}
            )
    return rows


def aggregate(labels, results: dict[str, list[Result]]) -> list[dict]:
    """For each label with at least one evaluated, finished seed: its rows' mean over those
    seeds (a run still training is left out: its early best.pt would move the mean)."""
    rows = []
    for label in labels:
        seeds = [
            [{**r, "method": label} for r in res.rows]
            for res in results.get(label, [])
            if res.in_tables
        ]
        if seeds:
            rows += mean_over_seeds(seeds)
    return rows


def write_table(
    name: str,
    title: str,
    labels,
    results,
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
    jobs = [(label, res) for label in labels for res in results.get(label, [])]
    missing = [
        f"{label} seed {res.job.seed}"
        for label, res in jobs
        if res.rows is None and not res.unfinished
    ]
    unfinished = [f"{label} seed {res.job.seed}" for label, res in jobs if res.unfinished]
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
    parts.append(markdown_table(rows) if rows else "(no runs evaluated yet)\n")
    runs = [
        f"- {label}"
        + (f", seed {res.job.seed} (`{res.job.folder}`)" if res.job.folder else "")
        + f": {res.status}"
        for label, res in jobs
    ]
    parts += [paper, "## Runs\n\n" + "\n".join(runs) + "\n"]
    (out / f"{name}.md").write_text("\n".join(parts))
    return rows


def paper_section(labels) -> str:
    """The paper's SR and RT of ``labels``, in the same layout."""
    return (
        "## The paper's numbers\n\n"
        + markdown_table(paper_rows(labels), METRICS[:2])
        + "\n(Averages recomputed from the printed, rounded values.)\n"
    )


SWEEP_PAPER = (
    "## The paper's numbers\n\nNone: its Sec. V-A says almost every value of τ_TP gives a "
    "similar success rate; appendix E (a separate PDF) shows the learning curves. "
    "τ_TP = 0.4 s is AFST seed 0.\n"
)


# ------------------------------------------------------------------------------ claims
def _sr(table, label) -> list[float]:
    return [table[label][s]["success_rate"] for s in SCENARIOS]


def _mean(values) -> float:
    return sum(values) / len(values)


def _missing(table, labels) -> list[str]:
    return [label for label in labels if not all(s in table.get(label, {}) for s in SCENARIOS)]


def _partial(holds: bool, text: str, missing: list[str]) -> tuple[bool | None, str]:
    """The verdict of a claim about every method of a table when some methods are missing: a
    fail among the present ones stands (no missing method can undo it; more seeds of the present
    ones can still move their means), a hold is not checked yet."""
    if not missing:
        return holds, text
    if holds:
        return None, f"missing: {', '.join(missing)}; so far {text}"
    return False, f"{text} ({', '.join(missing)} missing, which cannot undo the fail)"


def claim_c1(t2):
    """AFST has the highest SR in every scenario (ties count as highest)."""
    missing = _missing(t2, TABLE2)
    others = [m for m in TABLE2 if m != "AFST" and m not in missing]
    if "AFST" in missing or not others:
        return None, f"missing: {', '.join(missing)}"
    parts, holds = [], True
    for scenario in SCENARIOS:
        afst = t2["AFST"][scenario]["success_rate"]
        other = max(others, key=lambda m: t2[m][scenario]["success_rate"])
        best = t2[other][scenario]["success_rate"]
        holds &= afst >= best
        parts.append(f"{scenario} {afst:.3f} vs {best:.3f} ({other})")
    return _partial(holds, "AFST vs the best other: " + "; ".join(parts), missing)


def claim_c2(t2):
    """DWA and CAMDRL ≈ 0 (SR <= NEAR_ZERO) on spiral and zigzag."""
    if missing := _missing(t2, ("DWA", "CAMDRL")):
        return None, f"missing: {', '.join(missing)}"
    values = {
        (m, s): t2[m][s]["success_rate"] for m in ("DWA", "CAMDRL") for s in ("spiral", "zigzag")
    }
    text = "; ".join(f"{m} {s} {v:.3f}" for (m, s), v in values.items())
    return all(v <= NEAR_ZERO for v in values.values()), f"{text} (≈ 0: SR ≤ {NEAR_ZERO})"


def claim_c3(t3):
    """Every ablation has a lower average SR than AFST."""
    missing = _missing(t3, TABLE3)
    present = [m for m in ABLATIONS.values() if m not in missing]
    if "AFST" in missing or not present:
        return None, f"missing: {', '.join(missing)}"
    afst = _mean(_sr(t3, "AFST"))
    averages = {m: _mean(_sr(t3, m)) for m in present}
    text = f"average SR: AFST {afst:.3f}; " + ", ".join(f"{m} {v:.3f}" for m, v in averages.items())
    return _partial(all(v < afst for v in averages.values()), text, missing)


def claim_c4(sweep):
    """The average SR is flat (spread <= FLAT) for tau_TP 0.2-0.8 and lower at 0.1."""
    if missing := _missing(sweep, SWEEP):
        return None, f"missing: {', '.join(missing)}"
    averages = {tau: _mean(_sr(sweep, tau_label(tau))) for tau in TAUS}
    rest = [averages[tau] for tau in TAUS[1:]]
    spread = max(rest) - min(rest)
    text = (
        "average SR: "
        + ", ".join(f"{tau} s {v:.3f}" for tau, v in averages.items())
        + f"; spread over 0.2-0.8 s {spread:.3f} (flat: ≤ {FLAT})"
    )
    return spread <= FLAT and averages[0.1] < min(rest), text


def claim_c5(t2):
    """AFST needs fewer decisions (per successful episode) and less planning time (per episode)
    than CAMDRL, in every scenario where both succeed at least once."""
    if missing := _missing(t2, ("AFST", "CAMDRL")):
        return None, f"missing: {', '.join(missing)}"
    both = [
        s
        for s in SCENARIOS
        if not any(math.isnan(t2[m][s]["decisions"]) for m in ("AFST", "CAMDRL"))
    ]
    if not both:
        return None, "no scenario in which both AFST and CAMDRL succeed"
    holds, parts = True, []
    for key, what, scale, fmt in (
        ("decisions", "decisions", 1.0, "{:.1f}"),
        ("planning_time", "planning time [ms/episode]", 1000.0, "{:.2f}"),
    ):
        pairs = {s: (t2["AFST"][s][key] * scale, t2["CAMDRL"][s][key] * scale) for s in both}
        holds &= all(a < c for a, c in pairs.values())
        cells = ", ".join(f"{s} {fmt.format(a)}/{fmt.format(c)}" for s, (a, c) in pairs.items())
        parts.append(f"{what} AFST/CAMDRL: {cells}")
    return holds, "; ".join(parts)


def claim_c6(t2):
    """Trained on sparse only, AFST reaches SR >= GENERALISES in each unseen scenario."""
    if missing := _missing(t2, ("AFST",)):
        return None, f"missing: {', '.join(missing)}"
    values = {s: t2["AFST"][s]["success_rate"] for s in UNSEEN}
    text = ", ".join(f"{s} {v:.3f}" for s, v in values.items())
    return all(v >= GENERALISES for v in values.values()), f"AFST {text} (≥ {GENERALISES})"


def target_average(t2):
    """Issue 10's target: AFST's average SR over the five scenarios >= TARGET_AVERAGE."""
    if missing := _missing(t2, ("AFST",)):
        return None, f"missing: {', '.join(missing)}"
    average = _mean(_sr(t2, "AFST"))
    return average >= TARGET_AVERAGE, f"AFST average SR {average:.3f} (≥ {TARGET_AVERAGE})"


CLAIMS = (
    ("C1", "AFST has the highest SR in every scenario (Table II)", claim_c1, "t2"),
    ("C2", "DWA and CAMDRL ≈ 0 on spiral and zigzag", claim_c2, "t2"),
    ("C3", "every ablation lowers the average SR (Table III)", claim_c3, "t3"),
    ("C4", "the τ_TP sweep is flat for 0.2-0.8 s and worse at 0.1 s", claim_c4, "sweep"),
    (
        "C5",
        "AFST needs fewer decisions and less planning time per episode than CAMDRL",
        claim_c5,
        "t2",
    ),
    ("C6", "trained on sparse only, AFST generalises to the other four scenarios", claim_c6, "t2"),
    ("T1", f"target: AFST average SR ≥ {TARGET_AVERAGE}", target_average, "t2"),
)
PAPER_ONLY = {
    "C4": (
        None,
        "no numbers: Sec. V-A says almost every τ_TP gives a similar success rate; appendix E "
        "(a separate PDF) shows the learning curves",
    ),
    "C5": (
        all(a < c for a, c in zip(PAPER_PLANNING["AFST"], PAPER_PLANNING["CAMDRL"], strict=True)),
        "planning time (Table IV, real robot, no unit given) AFST/CAMDRL: Scatter1 "
        f"{PAPER_PLANNING['AFST'][0]}/{PAPER_PLANNING['CAMDRL'][0]}, Scatter2 "
        f"{PAPER_PLANNING['AFST'][1]}/{PAPER_PLANNING['CAMDRL'][1]}; no decision counts",
    ),
}
VERDICT = {True: "holds", False: "fails", None: "not checked"}


def check_claims(tables: dict[str, dict]) -> list[dict]:
    """Each claim on ``tables`` ({"t2"|"t3"|"sweep": {method: {scenario: row}}}) and on the
    paper's own numbers: [{"id", "claim", "verdict", "ours", "paper_verdict", "paper"}]."""
    paper = table_of(paper_rows(PAPER))
    out = []
    for cid, text, check, which in CLAIMS:
        ok, ours = check(tables[which])
        paper_ok, theirs = PAPER_ONLY.get(cid) or check(paper)
        out.append(
            {
                "id": cid,
                "claim": text,
                "verdict": VERDICT[ok],
                "ours": ours,
                "paper_verdict": VERDICT[paper_ok],
                "paper": theirs,
            }
        )
    return out


def claims_markdown(claims: list[dict], command: str, ignored: list[str]) -> str:
    lines = [
        "# The paper's claims on our runs\n",
        f"Made by `{command}`, from table2.csv, table3.csv and tau_sweep.csv (mean over seeds). "
        "The paper's column applies the same test to its own Tables II-IV. A method is "
        "missing here when the tables hold no finished run of it.\n",
        "| | claim | here | our numbers | paper | paper's numbers |",
        "|---|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(
            f"| {c['id']} | {c['claim']} | **{c['verdict']}** | {c['ours']} | "
            f"{c['paper_verdict']} | {c['paper']} |"
        )
    if ignored:
        lines += [
            "",
            "Folders not part of these sweeps (ignored): " + ", ".join(f"`{f}`" for f in ignored),
        ]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ curves
def plot_curves(groups: dict[str, dict[str, list[Path]]], out: Path, command: str) -> Path:
    """Validation SR against decisions and against training wall time, mean over seeds (band:
    min-max), one row of panels per group of runs."""
    plt = pyplot()
    fig, axes = plt.subplots(len(groups), 2, figsize=(11, 3.3 * len(groups)), squeeze=False)
    for row, (title, runs) in zip(axes, groups.items(), strict=True):
        for label, dirs in runs.items():
            curve = seed_mean_curve(dirs)
            if not len(curve["mean"]):
                continue
            n = f"{label} ({len(dirs)} seed{'s' if len(dirs) > 1 else ''})"
            for ax, x in ((row[0], curve["frames"] / 1e6), (row[1], curve["wall_time"] / 3600)):
                (line,) = ax.plot(x, curve["mean"], label=n)
                if len(dirs) > 1:
                    ax.fill_between(
                        x, curve["min"], curve["max"], color=line.get_color(), alpha=0.2
                    )
        row[0].set_xlabel("decisions [millions]")
        row[1].set_xlabel("training wall time [h]")
        for ax in row:
            ax.set_title(title, fontsize=9)
            ax.set_ylabel("validation SR")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        if row[0].lines:
            row[0].legend(fontsize=7)
    fig.suptitle(
        f"Validation SR (fixed sparse episodes), mean over seeds, band min-max; made by {command}",
        fontsize=8,
    )
    return save_figure(fig, out)


# ------------------------------------------------------------------------------ shipping
def ship(res: Result, runs: Path, target: Path) -> None:
    """Copy a job's config.json, evaluations (eval*.csv, one per budget), counters and the
    scalars of SHIPPED_LOGS to ``target/<folder>`` (what --runs needs to rebuild every output
    without checkpoints)."""
    src, dst = runs / res.job.folder, target / res.job.folder
    (dst / "logs" / "train" / "scalars").mkdir(parents=True, exist_ok=True)
    fresh = [p for p in sorted(src.glob("eval*.csv")) if evaluated_after(p, src / "best.pt")]
    for path in (src / "config.json", *fresh):
        shutil.copy2(path, dst / path.name)
    (dst / "counters.json").write_text(json.dumps(job_counters(src), indent=2) + "\n")
    for name in SHIPPED_LOGS:
        log = src / "logs" / "train" / "scalars" / f"{name}.csv"
        if log.is_file():
            shutil.copy2(log, dst / "logs" / "train" / "scalars" / log.name)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--runs", default="multirun/reproduce", help="the sweep folder")
    p.add_argument("--out", default="results/reproduce")
    p.add_argument("--episodes", type=int, default=500, help="test episodes per scenario")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = all cores)")
    p.add_argument("--ship", action="store_true", help="copy the jobs to <out>/runs")
    p.add_argument(
        "--max-decisions", type=int, help="test episodes time out after this many decisions"
    )
    p.add_argument("--max-sim-time", type=float, help="... or after this much simulated time [s]")
    argv = sys.argv[1:] if argv is None else argv
    a = p.parse_args(argv)
    command = shlex.join([".venv/bin/python", "experiments/reproduce.py", *argv])
    runs, out = Path(a.runs), Path(a.out)
    if a.max_decisions is not None and a.max_decisions < 1:
        p.error(f"--max-decisions must be a positive integer, got {a.max_decisions}")
    if a.max_sim_time is not None and not (math.isfinite(a.max_sim_time) and a.max_sim_time > 0):
        p.error(f"--max-sim-time must be a positive number of seconds, got {a.max_sim_time}")
    budget = Budget(a.max_decisions, a.max_sim_time)
    out.mkdir(parents=True, exist_ok=True)

    jobs = sweep_jobs()
    results: dict[str, list[Result]] = {}
    for job in jobs:
        res = load_job(job, runs, a.episodes, a.threads, budget)
        print(f"{job.folder}: {res.status}", flush=True)
        for label in job.labels:
            results.setdefault(label, []).append(res)
    dwa_cache = out / f"dwa.eval{budget.tag}.csv"
    dwa = cached_rows(dwa_cache, None, "dwa", a.episodes, a.threads, budget)
    results["DWA"] = [Result(Job("", ("DWA",), 0, "", ()), dwa, "not trained (evaluated here)")]

    tables = {
        "t2": write_table(
            "table2", "Table II", TABLE2, results, out, command, paper_section(TABLE2), budget
        ),
        "t3": write_table(
            "table3", "Table III", TABLE3, results, out, command, paper_section(TABLE3), budget
        ),
        "sweep": write_table(
            "tau_sweep",
            "τ_TP sweep (AFST, 1 seed)",
            SWEEP,
            results,
            out,
            command,
            SWEEP_PAPER,
            budget,
        ),
    }
    known = {j.folder for j in jobs}
    ignored = sorted(
        d.name
        for d in (runs.iterdir() if runs.is_dir() else [])
        if (d / "config.json").is_file() and d.name not in known
    )
    claims = check_claims({k: table_of(v) for k, v in tables.items()})
    (out / "claims.md").write_text(claims_markdown(claims, command, ignored))

    evaluated = [res for res in dict.fromkeys(r for v in results.values() for r in v) if res.rows]
    groups = {
        title: {
            label: [runs / r.job.folder for r in results[label] if r.in_tables]
            for label in labels
            if label != "DWA"
        }
        for title, labels in (
            ("Table II methods", TABLE2),
            ("Table III ablations", TABLE3),
            ("τ_TP sweep", SWEEP),
        )
    }
    plot_curves(groups, out / "curves.png", command)
    if a.ship:
        target = out / "runs"
        if target.resolve() == runs.resolve():
            raise SystemExit(f"--ship: the runs are {target} already")
        for res in evaluated:
            if res.job.folder:
                ship(res, runs, target)
    for c in claims:
        print(f"{c['id']} {c['verdict']}: {c['ours']}")
    names = ("table2.md", "table3.md", "tau_sweep.md", "curves.png", "claims.md")
    print("wrote " + ", ".join(str(out / n) for n in names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
