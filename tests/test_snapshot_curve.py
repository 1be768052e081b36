"""experiments/snapshot_curve.py: a run's snapshots evaluated once each, and the table's
closing mean and range over the last snapshots."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest
from tiny_runs import TINY_ARGS

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "snapshot_curve.py"
spec = importlib.util.spec_from_file_location("snapshot_curve", SCRIPT)
curve = importlib.util.module_from_spec(spec)
spec.loader.exec_module(curve)


def _rates(*values):
    """{scenario: SR}: the paper's five and spiral_narrow."""
    return dict(zip(curve.SCENARIOS, values, strict=True))


def test_the_closing_row_is_the_mean_and_range_of_the_last_snapshots():
    rates = [
        _rates(1.0, 0.5, 0.0, 0.0, 0.0, 0.0),  # average 0.3, left out with last=2
        _rates(1.0, 0.8, 0.2, 0.4, 0.1, 0.0),  # average 0.5
        _rates(0.9, 0.8, 0.6, 0.2, 0.5, 0.1),  # average 0.6
    ]
    names = ["epoch_00001", "epoch_00002", "epoch_00003"]
    text = curve.markdown(names, [4096, 8192, 12288], rates, last=2, episodes=100, seed=10000)
    rows = text.strip().splitlines()
    assert rows[4].startswith("| epoch_00001 | 0.00 M | 1.000 | 0.500 |") and rows[4].endswith(
        "| 0.300 |"
    )
    assert rows[-1].endswith("| 0.550 [0.50, 0.60] |")  # (0.5 + 0.6) / 2, by hand
    assert "| 0.950 [0.90, 1.00] |" in rows[-1]  # sparse: (1.0 + 0.9) / 2
    assert "| 0.050 [0.00, 0.10] |" in rows[-1]  # spiral_narrow
    assert rows[-1].startswith("| last 2: mean [min, max] |")


def test_a_snapshot_is_evaluated_once_and_read_back_after(tmp_path, cli, monkeypatch):
    """An ablation's snapshot (its policy is "afst-elu") is evaluated, cached, read back; a
    snapshot written again after its cache (a resumed run retrained it) is evaluated again."""
    run = tmp_path / "run"
    rc, _, err = cli(
        *TINY_ARGS, "total_frames=64", "ablation=elu", "snapshot_every=1", f"hydra.run.dir={run}"
    )
    assert rc == 0, err
    (snap,) = sorted((run / "snapshots").glob("*.pt"))
    cache = run / "snapshot_eval" / "epoch_00001.e2.s10000.csv"
    first = curve.evaluate_snapshot(snap, cache, episodes=2, seed=10000, threads=1)
    assert set(first) == set(curve.SCENARIOS) and cache.is_file()
    assert all(v in (0.0, 0.5, 1.0) for v in first.values())  # 2 episodes each

    def no_second_evaluation(*_args, **_kw):
        raise AssertionError("evaluated again")

    monkeypatch.setattr(curve, "evaluate_method", no_second_evaluation)
    assert curve.evaluate_snapshot(snap, cache, episodes=2, seed=10000, threads=1) == first
    with pytest.raises(AssertionError, match="evaluated again"):  # other settings: a new file
        curve.evaluate_snapshot(snap, cache.with_name("x.csv"), 2, 10000, 1)
    later = cache.stat().st_mtime + 10
    os.utime(snap, (later, later))  # the snapshot written after its cache
    with pytest.raises(AssertionError, match="evaluated again"):
        curve.evaluate_snapshot(snap, cache, 2, 10000, 1)
