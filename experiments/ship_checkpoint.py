"""Ship a trained policy: checkpoints/<name>.pt beside its resolved config, training log and
evaluation result.

    .venv/bin/python experiments/ship_checkpoint.py runs/afst/none/seed0/best.pt afst
    .venv/bin/python experiments/ship_checkpoint.py runs/camdrl/best.pt camdrl --scenarios sparse

Writes checkpoints/<name>.pt (atomically), checkpoints/<name>.config.json,
checkpoints/<name>.train.jsonl (the run's logged scalars, one JSON line per logged step, when the
checkpoint's folder has CSV logs) and checkpoints/<name>.eval.md / .eval.csv (afst-eval on the
test stream, seed 100000; ``--no-eval`` keeps an evaluation shipped before). ``--weights-only``
leaves out the optimisers' states (for the bigger networks: a mid-size checkpoint is 16 MB with
them, 5 MB without).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hydra.errors import HydraException

from afst_rl import kernel_pin
from afst_rl.checkpoint import load_checkpoint, save_checkpoint, weights_only
from afst_rl.evaluation.cli import check_eval_settings, compose_eval, evaluate_method
from afst_rl.evaluation.curves import training_log
from afst_rl.evaluation.policies import policy_name
from afst_rl.evaluation.tables import (
    average_note,
    markdown_table,
    paper_average,
    read_csv,
    write_csv,
)
from afst_rl.world import PAPER_SCENARIOS

# the paper's five and, beside them, the narrow spiral of the first reproduction
SCENARIOS = (*PAPER_SCENARIOS, "spiral_narrow")

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("source", help="a run's checkpoint (best.pt or last.pt)")
    p.add_argument("name", help="shipped name, e.g. afst, camdrl, sddqn")
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--scenarios", default=",".join(SCENARIOS))
    p.add_argument(
        "--merge",
        action="store_true",
        help="evaluate --scenarios only and keep the shipped evaluation's other scenarios",
    )
    p.add_argument("--threads", type=int, default=1)
    p.add_argument(
        "--no-eval", action="store_true", help="skip the evaluation (keep the shipped one)"
    )
    p.add_argument(
        "--eval-only",
        action="store_true",
        help="evaluate the shipped checkpoints/<name>.pt again and rewrite only its .eval.md / "
        ".eval.csv (source names the run it came from; nothing else is written)",
    )
    p.add_argument(
        "--weights-only",
        action="store_true",
        help="ship without the optimisers' states (a third of the size; init_from= still works, "
        "resume= does not)",
    )
    a = p.parse_args()
    kernel_pin.ensure_pinned()  # the table every CPU gives (afst_rl/kernel_pin.py)
    import torch  # after afst_rl, which chooses libgomp's wait policy before torch loads

    if a.eval_only and a.no_eval:
        p.error("--eval-only and --no-eval exclude each other")
    label = Path(a.name).name  # reproduce/afst-elu is labelled afst-elu in its tables
    ckpt = load_checkpoint(a.source)
    out = ROOT / "checkpoints"
    cfg = ckpt["config"]
    method = policy_name(cfg["method"], cfg.get("ablation", "none"))
    overrides = [
        f"method={method}",
        f"checkpoint={out / f'{a.name}.pt'}",
        f"label={label}",
        f"episodes={a.episodes}",
        f"scenarios=[{a.scenarios}]",
        f"threads={a.threads}",
        f"output_dir=outputs/ship/{a.name}",
    ]
    try:  # the evaluation's settings, the name among them, checked before anything is written
        eval_cfg = compose_eval(overrides)
        check_eval_settings(eval_cfg)
    except (ValueError, HydraException) as err:
        p.error(f"name {a.name!r}: {err}")
    if a.eval_only:
        ckpt = load_checkpoint(out / f"{a.name}.pt")  # what is shipped is what is evaluated
    else:
        payload = weights_only(ckpt) if a.weights_only else ckpt
        save_checkpoint(out / f"{a.name}.pt", {k: v for k, v in payload.items() if k != "version"})
        (out / f"{a.name}.config.json").write_text(json.dumps(ckpt["config"], indent=2) + "\n")
        log = training_log(Path(a.source).parent)
        if log:
            lines = "".join(json.dumps(row) + "\n" for row in log)
            (out / f"{a.name}.train.jsonl").write_text(lines)
            print(f"wrote {out / f'{a.name}.train.jsonl'}: {len(log)} logged steps")
    if a.no_eval:
        return
    rows = evaluate_method(eval_cfg)
    shipped = out / f"{a.name}.eval.csv"
    if a.merge and shipped.is_file():  # the shipped rows of the scenarios not evaluated now
        new = {r["scenario"]: r for r in rows}
        kept = {  # read_csv gives floats: the episode count stays an integer; one name
            r["scenario"]: {**r, "method": label, "episodes": int(r["episodes"])}
            for r in read_csv(shipped)
            if r["scenario"] not in new
        }
        every = {**kept, **new}
        rows = [every[s] for s in SCENARIOS if s in every]
        rows += [r for s, r in every.items() if s not in SCENARIOS]
    write_csv(rows, shipped)
    scenarios = ",".join(r["scenario"] for r in rows)
    c = ckpt["counters"]
    header = (
        f"# {a.name}: evaluation of `{a.name}.pt`\n\n"
        f"Trained for {c['epoch']} epochs, {c['frames']} decisions, {c['wall_time'] / 60:.0f} min of wall time "
        f"(2-core CPU, shared with other jobs). Evaluated on {a.episodes} fixed episodes per scenario "
        f"(seed 100000, Mode1, deterministic policy mean; policy forward "
        f"{eval_cfg.precision}, ATen kernels {torch.backends.cpu.get_cpu_capability()}: "
        f"{'the same table on every x86-64 CPU, docs/reproducibility.md' if eval_cfg.precision == 'fp64' else 'this CPU'}):\n\n"
        f"    .venv/bin/afst-eval method={method} checkpoint=checkpoints/{a.name}.pt label={label} scenarios=[{scenarios}] episodes={a.episodes}\n\n"
    )
    table = markdown_table(rows, average_over=paper_average(rows)) + average_note(rows)
    (out / f"{a.name}.eval.md").write_text(header + table)
    print(header + table)


if __name__ == "__main__":
    main()
