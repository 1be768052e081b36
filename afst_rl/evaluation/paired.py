"""Paired comparison of two evaluations on the same episodes (the same scenario and seed):
each episode arrived under both, under one only, or under neither, and McNemar's exact test
asks whether the one-only counts differ by more than chance."""

from __future__ import annotations

import csv
import math
from pathlib import Path


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value: twice the binomial(n = only_a + only_b, 1/2) tail at
    the smaller count, at most 1 (1.0 when no episode differs)."""
    n, k = only_a + only_b, min(only_a, only_b)
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


def read_episodes(path: str | Path) -> list[dict]:
    """The rows of an afst-eval episodes.csv."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: afst-eval writes episodes.csv beside results.csv "
            "(evaluate again with this version to get it)"
        )
    with path.open() as f:
        return list(csv.DictReader(f))


def paired_outcomes(a: list[dict], b: list[dict]) -> list[dict]:
    """One dict per scenario the two evaluations share: episodes, SR of each, the counts of
    episodes both / only a / only b / neither arrived in, and McNemar's exact p. The episodes
    pair by (scenario, index); a scenario whose episode indices differ is an error."""

    def arrived(rows: list[dict], scenario: str) -> dict[int, bool]:
        return {
            int(r["index"]): r["outcome"] == "arrived" for r in rows if r["scenario"] == scenario
        }

    in_b = {r["scenario"] for r in b}
    scenarios = [s for s in dict.fromkeys(r["scenario"] for r in a) if s in in_b]
    if not scenarios:
        raise ValueError("the two evaluations share no scenario")
    rows = []
    for scenario in scenarios:
        arrived_a, arrived_b = arrived(a, scenario), arrived(b, scenario)
        if arrived_a.keys() != arrived_b.keys():
            raise ValueError(
                f"{scenario}: the two evaluations ran different episodes ({len(arrived_a)} and "
                f"{len(arrived_b)}); evaluate both with the same seed= and episodes="
            )
        pairs = [(arrived_a[i], arrived_b[i]) for i in sorted(arrived_a)]
        only_a = sum(x and not y for x, y in pairs)
        only_b = sum(y and not x for x, y in pairs)
        rows.append(
            {
                "scenario": scenario,
                "episodes": len(pairs),
                "sr_a": sum(x for x, _ in pairs) / len(pairs),
                "sr_b": sum(y for _, y in pairs) / len(pairs),
                "both": sum(x and y for x, y in pairs),
                "only_a": only_a,
                "only_b": only_b,
                "neither": sum(not x and not y for x, y in pairs),
                "p_value": mcnemar_exact(only_a, only_b),
            }
        )
    return rows
