"""afst-bench: the simulator and training benchmarks run and say what they count (--json)."""

from __future__ import annotations

import json

import pytest

from afst_rl.cli import bench
from afst_rl.cpu import resolve_threads


def _json_rows(capsys) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]


def test_simulator_bench_json_rows(capsys):
    bench(["--json", "--sizes", "2", "4", "--seconds", "0.3", "--threads", "1"])
    rows = _json_rows(capsys)
    assert [r["num_envs"] for r in rows] == [2, 4]
    for r in rows:
        assert r["mode"] == "mode1"
        assert {"decisions_per_s", "step_decisions_per_s", "reset_ms"} <= set(r)
        # resets cost time, so counting them can only lower the rate
        assert 0 < r["decisions_per_s"] <= r["step_decisions_per_s"]


def test_training_bench_json_split(capsys):
    tiny = ["num_envs=8", "frames_per_batch=64", "minibatch_size=32", "network.hidden=16"]
    bench(["--train", "--json", "--epochs", "1", "--threads", "1", "--no-profile", *tiny])
    (row,) = _json_rows(capsys)
    assert (row["num_envs"], row["frames_per_batch"], row["minibatch_size"]) == (8, 64, 32)
    phases = [row[k] for k in ("collect_s", "advantage_s", "policy_s", "value_s")]
    assert all(p > 0 for p in phases)
    assert row["epoch_s"] == pytest.approx(sum(phases))
    # end-to-end rate: one epoch's decisions over at least the four phases' time
    assert 0 < row["decisions_per_s"] <= 64 / sum(phases) * 1.0001


def test_scale_passes_by_hand():
    """2 + 1 passes measured (policy 0.8 s, value 0.3 s per epoch): 10 + 10 passes cost
    0.4 s x 10 + 0.3 s x 10 = 7 s, plus collect 0.5 s and EGAE 0.1 s: 4096 / 7.6 s."""
    from afst_rl.training.bench import scale_passes

    measured = {
        "collect_s": 0.5,
        "advantage_s": 0.1,
        "policy_s": 0.8,
        "value_s": 0.3,
        "policy_iters": 2,
        "value_iters": 1,
        "frames_per_batch": 4096,
    }
    out = scale_passes(measured, 10, 10)
    assert out["passes_s"] == pytest.approx(7.0)
    assert out["epoch_s"] == pytest.approx(7.6)
    assert out["decisions_per_s"] == pytest.approx(4096 / 7.6)


def test_bench_overrides_need_train():
    with pytest.raises(SystemExit):
        bench(["num_envs=8"])


def test_resolve_threads(monkeypatch):
    monkeypatch.setattr("afst_rl.cpu.available_cores", lambda: 4)
    assert resolve_threads(0, 1) == 4
    assert resolve_threads(0, 3) == 1  # workers x threads <= cores
    assert resolve_threads(0, 8) == 1
    assert resolve_threads(3, 2) == 3  # an explicit threads= wins
    with pytest.raises(ValueError, match="threads must be an integer >= 0"):
        resolve_threads(-1)
