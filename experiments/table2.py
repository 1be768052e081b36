"""Table II (and III with --ablations): every method with a shipped checkpoint, 5 scenarios x 500.

.venv/bin/python experiments/table2.py                 # -> results/table2.md, results/table2.csv
.venv/bin/python experiments/table2.py --episodes 100  # quicker
.venv/bin/python experiments/table2.py --ablations     # -> results/table3.md (needs checkpoints/afst-*.pt)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from afst_rl.evaluation.cli import compose_eval, evaluate_method
from afst_rl.evaluation.tables import markdown_table, write_csv

ROOT = Path(__file__).resolve().parents[1]
TABLE2 = {
    "dwa": None,
    "camdrl": "checkpoints/camdrl.pt",
    "go_dwa": "checkpoints/go_dwa.pt",
    "sddqn": "checkpoints/sddqn.pt",
    "afst": "checkpoints/afst.pt",
}
TABLE3 = {f"afst-{a}": f"checkpoints/afst-{a}.pt" for a in ("elu", "tp", "egae", "smdp")} | {
    "afst": "checkpoints/afst.pt"
}


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--ablations", action="store_true")
    a = p.parse_args()
    methods = TABLE3 if a.ablations else TABLE2
    name = "table3" if a.ablations else "table2"
    rows = []
    for method, ckpt in methods.items():
        if ckpt is not None and not (ROOT / ckpt).is_file():
            print(f"skip {method}: {ckpt} not found")
            continue
        overrides = [
            f"method={method}",
            f"episodes={a.episodes}",
            f"output_dir=outputs/{name}/{method}",
        ]
        if ckpt:
            overrides.append(f"checkpoint={ROOT / ckpt}")
        rows += evaluate_method(compose_eval(overrides))
    out = ROOT / "results"
    write_csv(rows, out / f"{name}.csv")
    table = markdown_table(rows)
    (out / f"{name}.md").write_text(
        f"# {name}: {a.episodes} episodes per scenario, seed 100000, mode1\n\n{table}"
    )
    print(table)


if __name__ == "__main__":
    main()
