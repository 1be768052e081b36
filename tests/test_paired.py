"""Paired comparison of two evaluations: McNemar's exact test against hand computations, the
pairing by episode (scenario, seed, index), and afst-eval's episodes.csv against its own
results.csv."""

import csv
import importlib.util
import math
from pathlib import Path

import pytest

from afst_rl.evaluation.cli import main as eval_main
from afst_rl.evaluation.paired import mcnemar_exact, paired_outcomes, read_episodes

FAST = ["dwa.v_samples=5", "dwa.w_samples=7", "threads=1", "figures=0"]
ROOT = Path(__file__).resolve().parents[1]
# an episodes.csv afst-eval wrote before it recorded the seed (no seed column)
LEGACY = ROOT / "results" / "crowd" / "afst_mode2" / "episodes.csv"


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


def _rows(outcomes, scenario="s", seed="100000", first=0):
    """episodes.csv rows as csv.DictReader reads them (seed None: a file without the column)."""
    rows = [
        {"scenario": scenario, "seed": seed, "index": str(first + i), "outcome": o}
        for i, o in enumerate(outcomes)
    ]
    if seed is None:
        for r in rows:
            del r["seed"]
    return rows


def _paired_outcomes_script():
    """experiments/paired_outcomes.py as a module."""
    path = ROOT / "experiments" / "paired_outcomes.py"
    spec = importlib.util.spec_from_file_location("paired_outcomes_script", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
    with pytest.raises(ValueError, match="other indices"):
        paired_outcomes(_rows(["arrived"] * 3), _rows(["arrived"] * 3, first=3))
    with pytest.raises(ValueError, match="appears twice in evaluation b"):
        paired_outcomes(_rows(["arrived"]), _rows(["arrived"]) * 2)


def test_paired_outcomes_refuse_evaluations_of_other_seeds():
    """Episode i of seed 100000 is not episode i of seed 7: the same indices do not pair."""
    a, b = _rows(["arrived"] * 4), _rows(["arrived"] * 4, seed="7")
    with pytest.raises(
        ValueError, match=r"ran different episodes \(seed 100000 in a, seed 7 in b\)"
    ):
        paired_outcomes(a, b)
    both = a + _rows(["timeout"] * 4, seed="7")  # two streams in one file pair stream by stream
    (row,) = paired_outcomes(both, list(reversed(both)))
    assert (row["episodes"], row["both"], row["neither"]) == (8, 4, 4)


def test_files_without_a_seed_column_pair_by_index_with_a_warning():
    a = _rows(["arrived", "timeout", "arrived"], seed=None)
    b = _rows(["arrived", "arrived", "collision"], seed=None)
    with pytest.warns(
        UserWarning, match="evaluation a and b have no seed column.*cannot be checked"
    ):
        (row,) = paired_outcomes(a, b)
    assert (row["both"], row["only_a"], row["only_b"], row["neither"]) == (1, 1, 1, 0)
    with pytest.warns(UserWarning, match="evaluation b have no seed column"):
        (mixed,) = paired_outcomes(_rows(["arrived", "timeout", "arrived"]), b)
    assert mixed == row


def test_the_script_refuses_other_seeds_and_warns_on_old_files(tmp_path, capsys):
    script = _paired_outcomes_script()
    for name, seed in (("a", "100000"), ("b", "7")):
        (tmp_path / name).mkdir()
        rows = _rows(["arrived", "timeout"], seed=seed)
        lines = ["scenario,seed,index,outcome"] + [
            f"{r['scenario']},{r['seed']},{r['index']},{r['outcome']}" for r in rows
        ]
        (tmp_path / name / "episodes.csv").write_text("\n".join(lines) + "\n")
    assert script.main([str(tmp_path / "a"), str(tmp_path / "b")]) == 2
    out = capsys.readouterr()
    (line,) = out.err.splitlines()
    assert line.startswith("error: s: the two evaluations ran different episodes (seed 100000")
    assert "McNemar" not in out.out  # no p-value printed
    assert script.main([str(LEGACY), str(LEGACY.parent)]) == 0  # a shipped file of before
    out = capsys.readouterr()
    (line,) = out.err.splitlines()
    assert line.startswith("warning: ") and "seeds cannot be checked" in line
    assert "| dynamic | " in out.out
    assert (
        script.main(
            [
                str(LEGACY.parents[1] / "mode2" / "logs" / "train" / "scalars" / "episodes.csv"),
                str(LEGACY),
            ]
        )
        == 2
    )
    assert "is not an afst-eval episodes.csv" in capsys.readouterr().err


def test_afst_eval_writes_episodes_that_agree_with_its_table(tmp_path):
    """episodes.csv has one row per episode, and its outcome shares are the table's rates."""
    args = ["method=dwa", "scenarios=[sparse,dense]", "episodes=6", "num_envs=3", *FAST]
    assert eval_main([*args, f"output_dir={tmp_path}"]) == 0
    episodes = read_episodes(tmp_path / "episodes.csv")
    assert {r["seed"] for r in episodes} == {"100000"}  # afst-eval's default seed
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


@pytest.mark.parametrize("backend", ["sim", "robot"])
def test_episode_rows_record_the_runs_seed(tmp_path, backend):
    from afst_rl.evaluation.cli import compose_eval, evaluate_method

    args = ["method=dwa", "scenario=sparse", "episodes=2", "num_envs=2", *FAST, "seed=7"]
    cfg = compose_eval([*args, f"backend={backend}", f"output_dir={tmp_path}"])
    rows: list[dict] = []
    evaluate_method(cfg, [], rows)
    assert [(r["seed"], r["index"]) for r in rows] == [(7, 0), (7, 1)]
