"""Compare two afst-eval runs episode by episode (same scenarios, seed and episodes):

    .venv/bin/python experiments/paired_outcomes.py outputs/eval/a outputs/eval/b

For each shared scenario it prints both success rates, how many episodes arrived under both,
under one only, under neither, and McNemar's exact two-sided p-value for the one-only counts.
Two runs of other seeds or episodes are refused (one ``error:`` line, exit status 2); an
episodes.csv written before afst-eval recorded the seed is paired by index with a warning.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from afst_rl.evaluation.paired import paired_outcomes, read_episodes


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("a", help="an afst-eval output folder (or its episodes.csv)")
    p.add_argument("b", help="another one, on the same episodes")
    args = p.parse_args(argv)

    def episodes(where: str) -> list[dict]:
        path = Path(where)
        return read_episodes(path / "episodes.csv" if path.is_dir() else path)

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rows = paired_outcomes(episodes(args.a), episodes(args.b))
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    print(f"a = {args.a}\nb = {args.b}\n")
    print("| scenario | episodes | SR a | SR b | both | only a | only b | neither | McNemar p |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['scenario']} | {r['episodes']} | {r['sr_a']:.3f} | {r['sr_b']:.3f} | "
            f"{r['both']} | {r['only_a']} | {r['only_b']} | {r['neither']} | {r['p_value']:.3f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
