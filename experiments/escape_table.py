"""Evidence table for "what makes the escape work": each row is a checkpoint evaluated one way.

.venv/bin/python experiments/escape_table.py ROW [ROW ...] --episodes 200 --out results/escape/evidence.md

--append adds the rows to an existing table of the same episodes, seed and scenarios instead of
rewriting it (the evaluations are deterministic on a given thread count, --threads, 1 unless
said, so the rows already there need no rerun).

A ROW is ``label=checkpoint[,sample][,cap=SECONDS]``: ``sample`` evaluates the sampled policy
(seeded) instead of the mean, ``cap=8`` lets the env execute durations up to 8 s instead of the
checkpoint's cap. Episodes come from the validation stream (seed 10000) unless --seed: tune
here, report on the test stream (afst-eval, seed 100000). Columns: the checkpoint's training
decisions, SR per scenario and on average, the median executed duration in trap and in open
states, and the share of decisions at the duration cap.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from afst_rl import kernel_pin
from afst_rl.checkpoint import load_checkpoint, write_text_atomic
from afst_rl.cpu import configure_threads
from afst_rl.episodes import run_episodes
from afst_rl.evaluation.durations import split_durations
from afst_rl.evaluation.policies import load_learned
from afst_rl.training.factory import make_env
from afst_rl.world import PAPER_SCENARIOS, make_scenario

# the paper's five (the rebuilt spiral of issue 23) and, beside them, not in the average, the
# narrow spiral that the rows before issue 23 called "spiral"
SCENARIOS = (*PAPER_SCENARIOS, "spiral_narrow")


def parse_row(text: str) -> dict:
    """``label=path[,sample][,cap=S]`` -> dict(label, checkpoint, sample, cap). The options are
    read from the right, so a label may contain commas and "=" (a path may not contain ",")."""
    head, options = text, []
    while "," in head:
        rest, option = head.rsplit(",", 1)
        if option != "sample" and not option.startswith("cap="):
            break
        head, options = rest, [option, *options]
    if "=" not in head:
        raise SystemExit(f"row {text!r}: expected label=checkpoint[,sample][,cap=SECONDS]")
    label, path = head.rsplit("=", 1)  # a label may itself contain "="
    if "," in path:
        raise SystemExit(
            f"row {text!r}: unknown option {path.split(',', 1)[1]!r} (sample, cap=SECONDS)"
        )
    row = {"label": label, "checkpoint": path, "sample": False, "cap": None}
    for option in options:
        if option == "sample":
            row["sample"] = True
        else:
            row["cap"] = float(option[4:])
    return row


def evaluate_row(
    row: dict, episodes: int, seed: int, scenarios=SCENARIOS, precision: str = "fp64"
) -> dict:
    loaded = load_learned(row["checkpoint"], precision=precision)
    action = loaded.action
    if row["cap"] is not None:
        action = dataclasses.replace(action, duration_cap=row["cap"])
    frames = load_checkpoint(row["checkpoint"]).get("counters", {}).get("frames")
    result = {**row, "frames": frames, "sr": {}, "trap": [], "open": []}
    for name in scenarios:
        scenario = make_scenario(name)
        env = make_env(
            scenario, num_envs=min(episodes, 100), seed=seed, action=action, track_return=False
        )
        summary = run_episodes(
            env,
            loaded.policy,
            episodes,
            deterministic=not row["sample"],
            record_paths=episodes,
            sample_seed=seed,
        )
        result["sr"][name] = summary.success_rate
        split = split_durations(
            [scenario.episode(seed, r.index) for r in summary.records], summary.records
        )
        result["trap"].append(split["trap"])
        result["open"].append(split["open"])
        print(f"  {row['label']:<28} {name:>7}: SR {summary.success_rate:.3f}", flush=True)
    trap, open_ = np.concatenate(result["trap"]), np.concatenate(result["open"])
    every = np.concatenate([trap, open_])
    cap = action.duration_cap
    result.update(
        median_trap=float(np.median(trap)) if len(trap) else float("nan"),
        median_open=float(np.median(open_)) if len(open_) else float("nan"),
        at_cap=float((every >= cap - 1e-4).mean()) if len(every) else float("nan"),
    )
    return result


def markdown(
    results: list[dict], episodes: int, seed: int, scenarios=SCENARIOS, precision: str = "fp32"
) -> str:
    head = "| run | policy | cap [s] | decisions | " + " | ".join(scenarios)
    head += " | average | median d trap / open [s] | at cap |"
    averaged = [s for s in scenarios if s in PAPER_SCENARIOS] or list(scenarios)
    lines = [
        f"Validation stream seed {seed}, first {episodes} episodes per scenario, Mode1. The average "
        f"is over {', '.join(averaged)}"
        + (
            " (spiral_narrow, the narrow spiral of the first reproduction, is not the paper's)."
            if "spiral_narrow" in scenarios
            else "."
        )
        + (  # tables before the CPU-independent forward say nothing (fp32, Intel machines)
            f" Policy forward {precision}, ATen kernels pinned to AVX2: the same on every CPU."
            if precision == "fp64"
            else ""
        ),
        "",
        head,
        "|" + "---|" * (len(scenarios) + 7),
    ]
    for r in results:
        srs = [r["sr"][s] for s in scenarios]
        average = np.mean([r["sr"][s] for s in averaged])
        frames = f"{r['frames'] / 1e6:.2f} M" if r["frames"] else "?"
        cap = r["cap"] if r["cap"] is not None else "ckpt"
        lines.append(
            f"| {r['label']} | {'sampled' if r['sample'] else 'mean'} | {cap} | {frames} | "
            + " | ".join(f"{v:.3f}" for v in srs)
            + f" | {average:.3f} | {r['median_trap']:.2f} / {r['median_open']:.2f} | "
            f"{r['at_cap']:.1%} |"
        )
    return "\n".join(lines) + "\n"


def append_rows(existing: str, table: str, out: Path) -> str:
    """The table ``existing`` (as written to ``out``) with the rows of ``table`` added; a
    SystemExit when their headings differ (other episodes, seed or scenarios)."""
    old, new = existing.splitlines(), table.splitlines()
    if old[:4] != new[:4]:
        raise SystemExit(
            f"--append: {out} is a table of other settings; its heading is\n  {old[0] if old else ''}\n"
            f"and these rows' is\n  {new[0]}\nuse the same --episodes, --seed and --scenarios, "
            "or write to another --out"
        )
    while old and not old[-1].strip():  # blank lines after the table
        old.pop()
    if not old[-1].startswith("|"):
        raise SystemExit(
            f"--append: {out} has text after its table; move it out, or write to another --out"
        )
    return "\n".join(old + new[4:]) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("rows", nargs="+", help="label=checkpoint[,sample][,cap=SECONDS]")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=10_000)
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    p.add_argument("--out", default="results/escape/evidence.md")
    p.add_argument("--append", action="store_true", help="add the rows to --out's table")
    p.add_argument("--threads", type=int, default=1, help="torch threads (0 = all cores)")
    p.add_argument(
        "--precision",
        default="fp64",
        choices=["fp64", "fp32"],
        help="policy forward: fp64 (the same table on every CPU) or fp32 (the tables written "
        "before it; --append to one of those needs fp32)",
    )
    a = p.parse_args()
    kernel_pin.ensure_pinned()
    configure_threads(a.threads, who="escape_table")
    rows = [parse_row(r) for r in a.rows]
    out = Path(a.out)
    if a.append and not out.is_file():
        raise SystemExit(f"--append: {out} does not exist; run without --append to write it")
    heading = markdown([], a.episodes, a.seed, a.scenarios, a.precision)
    if a.append:  # refused before the evaluations run, not after
        append_rows(out.read_text(), heading, out)
    results = [evaluate_row(r, a.episodes, a.seed, a.scenarios, a.precision) for r in rows]
    table = markdown(results, a.episodes, a.seed, a.scenarios, a.precision)
    if a.append:
        table = append_rows(out.read_text(), table, out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, table)  # a table already there is never left half-written
    print(table)
    print(out)


if __name__ == "__main__":
    main()
