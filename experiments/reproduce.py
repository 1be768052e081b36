"""Issue 10: Tables II and III, the tau_TP sweep, the learning curves and the paper's claims
C1-C6, from the training jobs of conf/experiment/reproduce.yaml (every method trained on sparse
with the same budget; the jobs and the sweeps that train them are listed in :func:`sweep_jobs`).

    .venv/bin/python experiments/reproduce.py                  # the runs in multirun/reproduce
    .venv/bin/python experiments/reproduce.py --ship           # also copy each job's config,
                                                               #   evaluation and logs to
                                                               #   results/reproduce/runs/
    .venv/bin/python experiments/reproduce.py --runs results/reproduce/runs   # shipped runs
                                                               #   (their checkpoints: SHIPPED)
    .venv/bin/python experiments/reproduce.py --runs results/reproduce/runs --relabel-narrow
                                                               # once: caches from before
                                                               #   issue 23 (no evaluation)
    .venv/bin/python experiments/reproduce.py --max-decisions 2000 --max-sim-time 150 --out X
                                                               # the same tables with another
                                                               #   time-out, written to X

Each job folder's best.pt (best validation SR) is evaluated on the paper's five scenarios and
spiral_narrow (the narrow spiral of the first reproduction, not the paper's) x --episodes test
episodes (seed 100000, Mode1, policy mean) once: the rows are cached as eval.csv in the folder,
per scenario. A scenario the cache lacks (or has with another episode count) is evaluated
alone and appended to it; a best.pt newer than the cache makes the whole cache stale. A shipped
run (--runs results/reproduce/runs: no best.pt) is evaluated with its published checkpoint
(SHIPPED: seed 0 of each recipe) when that has the run's best.pt counters, else only read. DWA
is evaluated directly (cached as <out>/dwa.eval.csv). Writes to --out: table2.md/.csv,
table3.md/.csv, tau_sweep.md/.csv, curves.png and claims.md, each naming the command that made
it. With --max-decisions / --max-sim-time the test episodes get another time-out, and the
evaluations are cached as eval.<budget>.csv (e.g. eval.d2000-t150.csv) beside the default's.
Caches written before issue 23 rebuilt the spiral hold the narrow one as "spiral": rename those
rows once with --relabel-narrow (no evaluation; a cache that has spiral_narrow rows is left as
it is), and the next run evaluates the rebuilt spiral alone.
A job with neither best.pt nor a cached evaluation is listed as missing, with its sweep;
a job whose training has not finished is listed with its progress and left out of the tables'
means, the claims and the curves.

This script is the driver (the sweeps' jobs, evaluating, shipping, the curves); what it reads and
aggregates is afst_rl.evaluation.reproduction (job results, the tables) and
afst_rl.evaluation.claims (the claims).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import shutil
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from afst_rl.evaluation.claims import check_claims, claims_markdown
from afst_rl.evaluation.cli import compose_eval, evaluate_method
from afst_rl.evaluation.curves import seed_mean_curve
from afst_rl.evaluation.reproduction import (
    ABLATIONS,
    EVALUATED,
    SWEEP,
    SWEEP_PAPER,
    TABLE2,
    TABLE3,
    TEST_SEED,
    Budget,
    Job,
    Result,
    cached_rows,
    evaluated_after,
    job_counters,
    load_job,
    paper_section,
    relabel_narrow,
    table_of,
    tau_label,
    write_table,
)
from afst_rl.figures import pyplot, save_figure

TRAIN = "afst-train -m +experiment=reproduce"
# The published copies of the jobs' best.pt (experiments/ship_checkpoint.py), relative to the
# repository root, which the commands run from: what evaluates a shipped run, which has no
# best.pt, on a scenario its cached evaluation lacks.
SHIPPED = {
    "seed=0": "checkpoints/reproduce/afst.pt",
    "ablation=elu,seed=0": "checkpoints/reproduce/afst-elu.pt",
    "ablation=tp,seed=0": "checkpoints/reproduce/afst-tp.pt",
    "ablation=egae,seed=0": "checkpoints/reproduce/afst-egae.pt",
    "ablation=smdp,seed=0": "checkpoints/reproduce/afst-smdp.pt",
    "method=camdrl,seed=0": "checkpoints/camdrl.pt",
    "method=sddqn,seed=0": "checkpoints/sddqn.pt",
    "method=go_dwa,patience=10": "checkpoints/go_dwa.pt",
}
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
    return [
        replace(job, shipped=Path(SHIPPED[job.folder])) if job.folder in SHIPPED else job
        for job in jobs
    ]


# ------------------------------------------------------------------------------ evaluation
def evaluate(
    method: str,
    checkpoint: Path | None,
    episodes: int,
    threads: int,
    budget: Budget | None = None,
    scenarios: Sequence[str] = EVALUATED,
) -> list[dict]:
    """Test rows of one policy on ``scenarios`` (default: the paper's five and spiral_narrow;
    afst-eval's settings, no figures), with the time-out of ``budget`` (None: afst-eval's)."""
    overrides = [
        *(budget or Budget()).overrides,
        f"method={method}",
        f"episodes={episodes}",
        f"scenarios=[{','.join(scenarios)}]",
        f"seed={TEST_SEED}",
        f"threads={threads}",
        "figures=0",
    ]
    if checkpoint is not None:
        overrides.append(f"checkpoint='{checkpoint}'")  # job folders hold '=' and ','
    return evaluate_method(compose_eval(overrides))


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
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (0 = all cores; 1: afst-eval's default)",
    )
    p.add_argument("--ship", action="store_true", help="copy the jobs to <out>/runs")
    p.add_argument(
        "--max-decisions", type=int, help="test episodes time out after this many decisions"
    )
    p.add_argument("--max-sim-time", type=float, help="... or after this much simulated time [s]")
    p.add_argument(
        "--relabel-narrow",
        action="store_true",
        help="rename the spiral rows of evaluations cached before issue 23 (the narrow spiral) "
        "to spiral_narrow, in <runs>/*/eval*.csv and <out>/**/dwa.eval*.csv, then exit",
    )
    argv = sys.argv[1:] if argv is None else argv
    a = p.parse_args(argv)
    command = shlex.join([".venv/bin/python", "experiments/reproduce.py", *argv])
    runs, out = Path(a.runs), Path(a.out)
    if a.max_decisions is not None and a.max_decisions < 1:
        p.error(f"--max-decisions must be a positive integer, got {a.max_decisions}")
    if a.max_sim_time is not None and not (math.isfinite(a.max_sim_time) and a.max_sim_time > 0):
        p.error(f"--max-sim-time must be a positive number of seconds, got {a.max_sim_time}")
    budget = Budget(a.max_decisions, a.max_sim_time)
    if a.relabel_narrow:
        for cache in [*sorted(runs.glob("*/eval*.csv")), *sorted(out.glob("**/dwa.eval*.csv"))]:
            print(f"{cache}: {relabel_narrow(cache)} spiral row(s) renamed spiral_narrow")
        return 0
    out.mkdir(parents=True, exist_ok=True)

    def test_rows(method: str, checkpoint: Path | None, scenarios: Sequence[str]) -> list[dict]:
        where = checkpoint or "no checkpoint"
        print(f"evaluating {method} ({where}) on {', '.join(scenarios)}", flush=True)
        return evaluate(method, checkpoint, a.episodes, a.threads, budget, scenarios)

    jobs = sweep_jobs()
    results: dict[str, list[Result]] = {}
    for job in jobs:
        res = load_job(job, runs, a.episodes, budget, test_rows)
        print(f"{job.folder}: {res.status}", flush=True)
        for label in job.labels:
            results.setdefault(label, []).append(res)
    dwa_cache = out / f"dwa.eval{budget.tag}.csv"
    dwa = cached_rows(dwa_cache, None, a.episodes, lambda s: test_rows("dwa", None, s))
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
