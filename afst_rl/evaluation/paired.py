"""Paired comparison of two evaluations on the same episodes (the same scenario, seed and index):
each episode arrived under both, under one only, or under neither, and McNemar's exact test
asks whether the one-only counts differ by more than chance."""

from __future__ import annotations

import csv
import math
import warnings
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
        reader = csv.DictReader(f)
        lacking = [
            k for k in ("scenario", "index", "outcome") if k not in (reader.fieldnames or ())
        ]
        if lacking:
            raise ValueError(
                f"{path} is not an afst-eval episodes.csv: it has no {', '.join(lacking)} "
                "column(s); pass the episodes.csv afst-eval writes beside results.csv"
            )
        return list(reader)


def _outcomes(rows: list[dict], scenario: str, with_seed: bool, which: str) -> dict[tuple, bool]:
    """(seed, index) -> arrived of one evaluation's episodes of ``scenario`` (seed None when
    it is not checked); an episode listed twice is an error."""
    out: dict[tuple, bool] = {}
    for r in rows:
        if r["scenario"] != scenario:
            continue
        key = (str(r["seed"]) if with_seed else None, int(r["index"]))
        if key in out:
            seed = "" if key[0] is None else f"seed {key[0]}, "
            raise ValueError(
                f"{scenario}: episode ({seed}index {key[1]}) appears twice in evaluation {which}; "
                "pair the episodes.csv of single afst-eval runs"
            )
        out[key] = r["outcome"] == "arrived"
    return out


def paired_outcomes(a: list[dict], b: list[dict]) -> list[dict]:
    """One dict per scenario the two evaluations share: episodes, SR of each, the counts of
    episodes both / only a / only b / neither arrived in, and McNemar's exact p. The episodes
    pair by (scenario, seed, index); a scenario whose (seed, index) sets differ is an error.
    Rows without a ``seed`` column (episodes.csv written before it existed) pair by (scenario,
    index) only, with a warning (:class:`UserWarning`) that the seeds cannot be checked."""
    missing = [name for name, rows in (("a", a), ("b", b)) if rows and "seed" not in rows[0]]
    if missing:
        warnings.warn(
            f"the episodes of evaluation {' and '.join(missing)} have no seed column (written "
            "before afst-eval recorded it): pairing by (scenario, index) only, so the seeds "
            "cannot be checked; make sure both ran the same seed=",
            UserWarning,
            stacklevel=2,
        )
    with_seed = not missing
    in_b = {r["scenario"] for r in b}
    scenarios = [s for s in dict.fromkeys(r["scenario"] for r in a) if s in in_b]
    if not scenarios:
        raise ValueError("the two evaluations share no scenario")
    rows = []
    for scenario in scenarios:
        arrived_a = _outcomes(a, scenario, with_seed, "a")
        arrived_b = _outcomes(b, scenario, with_seed, "b")
        if arrived_a.keys() != arrived_b.keys():
            seeds_a = sorted({seed for seed, _ in arrived_a})
            seeds_b = sorted({seed for seed, _ in arrived_b})
            which = (
                f"seed {', '.join(seeds_a)} in a, seed {', '.join(seeds_b)} in b"
                if seeds_a != seeds_b
                else f"{len(arrived_a)} and {len(arrived_b)} episodes"
                if len(arrived_a) != len(arrived_b)
                else "the same number of episodes, at other indices"
            )
            raise ValueError(
                f"{scenario}: the two evaluations ran different episodes ({which}); evaluate "
                "both with the same seed= and episodes="
            )
        pairs = [(arrived_a[k], arrived_b[k]) for k in arrived_a]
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
