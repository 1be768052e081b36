"""Paired comparison of two evaluations: McNemar's exact test against hand computations, the
pairing by episode, and afst-eval's episodes.csv against its own results.csv."""

import csv
import math

import pytest

from afst_rl.evaluation.cli import main as eval_main
from afst_rl.evaluation.paired import mcnemar_exact, paired_outcomes, read_episodes

FAST = ["dwa.v_samples=5", "dwa.w_samples=7", "threads=1", "figures=0"]


def test_mcnemar_exact_against_hand_computations():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(3, 3) == 1.0  # twice a tail above one half: capped
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32)  # 2 * P(X <= 0), X ~ B(5, 1/2)
    assert mcnemar_exact(1, 9) == pytest.approx(2 * (1 + 10) / 1024)
    assert mcnemar_exact(9, 1) == mcnemar_exact(1, 9)
    # against a hand-written binomial tail for every split of 12 differing episodes
    for k in range(13):
        tail = sum(
            math.factorial(12) / (math.factorial(i) * math.factorial(12 - i))
            for i in range(min(k, 12 - k) + 1)
        )
        assert mcnemar_exact(k, 12 - k) == pytest.approx(min(1.0, 2 * tail / 4096))


def _rows(outcomes, scenario="s"):
    return [{"scenario": scenario, "index": str(i), "outcome": o} for i, o in enumerate(outcomes)]


def test_paired_outcomes_count_each_episode_once_by_index():
    a = _rows(["arrived", "arrived", "collision", "timeout", "arrived"])
    b = _rows(["arrived", "timeout", "arrived", "collision", "collision"])
    (row,) = paired_outcomes(a, list(reversed(b)))  # pairs by index, not by order
    assert (row["both"], row["only_a"], row["only_b"], row["neither"]) == (1, 2, 1, 1)
    assert (row["sr_a"], row["sr_b"], row["episodes"]) == (0.6, 0.4, 5)
    assert row["p_value"] == pytest.approx(mcnemar_exact(2, 1))


def test_paired_outcomes_refuse_different_episodes():
    with pytest.raises(ValueError, match="ran different episodes"):
        paired_outcomes(_rows(["arrived"] * 3), _rows(["arrived"] * 4))
    with pytest.raises(ValueError, match="share no scenario"):
        paired_outcomes(_rows(["arrived"], "x"), _rows(["arrived"], "y"))
    with pytest.raises(FileNotFoundError, match="episodes.csv"):
        read_episodes("/nonexistent/episodes.csv")


def test_afst_eval_writes_episodes_that_agree_with_its_table(tmp_path):
    """episodes.csv has one row per episode, and its outcome shares are the table's rates."""
    args = ["method=dwa", "scenarios=[sparse,dense]", "episodes=6", "num_envs=3", *FAST]
    assert eval_main([*args, f"output_dir={tmp_path}"]) == 0
    episodes = read_episodes(tmp_path / "episodes.csv")
    with open(tmp_path / "results.csv") as f:
        table = {r["scenario"]: r for r in csv.DictReader(f)}
    for scenario in ("sparse", "dense"):
        mine = [r for r in episodes if r["scenario"] == scenario]
        assert sorted(int(r["index"]) for r in mine) == list(range(6))
        for outcome, rate in (("arrived", "success_rate"), ("collision", "collision_rate")):
            share = sum(r["outcome"] == outcome for r in mine) / 6
            assert share == pytest.approx(float(table[scenario][rate]))
    (same,) = [r for r in paired_outcomes(episodes, episodes) if r["scenario"] == "sparse"]
    assert same["only_a"] == same["only_b"] == 0 and same["p_value"] == 1.0
