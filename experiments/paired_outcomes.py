"""Compare two afst-eval runs episode by episode (same scenarios, seed and episodes):

    .venv/bin/python experiments/paired_outcomes.py outputs/eval/a outputs/eval/b

For each shared scenario it prints both success rates, how many episodes arrived under both,
under one only, under neither, and McNemar's exact two-sided p-value for the one-only counts.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from afst_rl.evaluation.paired import paired_outcomes, read_episodes


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("a", help="an afst-eval output folder (or its episodes.csv)")
    p.add_argument("b", help="another one, on the same episodes")
    args = p.parse_args()

    def episodes(where: str) -> list[dict]:
        path = Path(where)
        return read_episodes(path / "episodes.csv" if path.is_dir() else path)

    print(f"a = {args.a}\nb = {args.b}\n")
    print("| scenario | episodes | SR a | SR b | both | only a | only b | neither | McNemar p |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in paired_outcomes(episodes(args.a), episodes(args.b)):
        print(
            f"| {r['scenario']} | {r['episodes']} | {r['sr_a']:.3f} | {r['sr_b']:.3f} | "
            f"{r['both']} | {r['only_a']} | {r['only_b']} | {r['neither']} | {r['p_value']:.3f} |"
        )


if __name__ == "__main__":
    main()
