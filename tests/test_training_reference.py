"""Same numbers as recorded: a fixed-seed 2-epoch run of PPO (AFST) and of SDDQN gives the
per-epoch losses and checkpoint tensors in tests/data/training_reference.json.

The reference comes from commit 0c255b0 (before issue 12 split training/ppo.py into one trainer
per algorithm); tests/data/record_training_reference.py rewrites it. The tolerances admit a
different float summation order (rtol=1e-5, atol=1e-6), not different math.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch
from torch.testing import assert_close

DATA = Path(__file__).with_name("data")
_spec = importlib.util.spec_from_file_location(
    "record_training_reference", DATA / "record_training_reference.py"
)
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)
REFERENCE = json.loads(record.REFERENCE.read_text())


def _close(actual, expected, what: str) -> None:
    assert_close(
        torch.tensor(actual, dtype=torch.float64),
        torch.tensor(expected, dtype=torch.float64),
        rtol=1e-5,
        atol=1e-6,
        msg=lambda m: f"{what}: {m}",
    )


@pytest.mark.parametrize("name", ["ppo", "sddqn"])
def test_two_epochs_match_the_recorded_run(name, tmp_path):
    got, want = record.run_reference(name, tmp_path), REFERENCE[name]
    # counters added after the recording (evals_since_best: patience) start at 0
    added = {k: got["counters"][k] for k in got["counters"].keys() - want["counters"].keys()}
    assert added == {"evals_since_best": 0}
    assert {k: got["counters"][k] for k in want["counters"]} == want["counters"]
    assert got["losses"].keys() == want["losses"].keys()
    for key, values in want["losses"].items():
        _close(got["losses"][key], values, f"{name} {key}")
    assert got["tensors"].keys() == want["tensors"].keys()
    for key, stats in want["tensors"].items():
        assert got["tensors"][key]["shape"] == stats["shape"], key
        for stat in ("sum", "abs_sum", "head"):
            _close(got["tensors"][key][stat], stats[stat], f"{name} {key} {stat}")
