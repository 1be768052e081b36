"""Table II (and III with --ablations) from the shipped checkpoints, 5 scenarios x 500 episodes.

    .venv/bin/python experiments/table2.py                 # -> results/table2.{md,csv}
    .venv/bin/python experiments/table2.py --rerun         # re-evaluate instead of reading
                                                           #    checkpoints/<method>.eval.csv
    .venv/bin/python experiments/table2.py --ablations     # -> results/table3.{md,csv}

Each learned method's rows come from ``checkpoints/<name>.eval.csv`` (written by
experiments/ship_checkpoint.py with the same settings) unless --rerun; DWA is evaluated here.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from afst_rl.evaluation.cli import compose_eval, evaluate_method
from afst_rl.evaluation.tables import markdown_table, read_csv, write_csv
from afst_rl.world import PAPER_SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ",".join(PAPER_SCENARIOS)
TABLE2 = {"dwa": None, "camdrl": "camdrl", "go_dwa": "go_dwa", "sddqn": "sddqn", "afst": "afst"}
TABLE3 = {f"afst-{a}": f"afst-{a}" for a in ("elu", "tp", "egae", "smdp")} | {"afst": "afst"}


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--ablations", action="store_true")
    p.add_argument("--rerun", action="store_true")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args()
    methods = TABLE3 if a.ablations else TABLE2
    name = "table3" if a.ablations else "table2"
    rows = []
    for method, ckpt in methods.items():
        cached = (
            ROOT / "checkpoints" / f"{ckpt}.eval.csv"
            if ckpt
            else ROOT / "results" / f"{method}.eval.csv"
        )
        if cached.is_file() and not a.rerun:
            rows += read_csv(cached)
            continue
        if ckpt is not None and not (ROOT / "checkpoints" / f"{ckpt}.pt").is_file():
            print(f"skip {method}: checkpoints/{ckpt}.pt not found")
            continue
        overrides = [
            f"method={method}",
            f"episodes={a.episodes}",
            f"scenarios=[{SCENARIOS}]",
            f"threads={a.threads}",
            f"output_dir=outputs/{name}/{method}",
        ]
        if ckpt:
            overrides.append(f"checkpoint={ROOT / 'checkpoints' / f'{ckpt}.pt'}")
        new = evaluate_method(compose_eval(overrides))
        if ckpt is None:
            write_csv(new, cached)
        rows += new
    out = ROOT / "results"
    write_csv(rows, out / f"{name}.csv")
    table = markdown_table(rows)
    (out / f"{name}.md").write_text(
        f"# {name}: {a.episodes} episodes per scenario, seed 100000, Mode1, deterministic policies\n\nMade by `python experiments/{Path(__file__).name}{' --ablations' if a.ablations else ''}`.\n\n{table}"
    )
    print(table)


if __name__ == "__main__":
    main()
