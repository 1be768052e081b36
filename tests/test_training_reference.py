"""Same numbers as recorded: a fixed-seed 2-epoch run of PPO (AFST) and of SDDQN gives the
per-epoch losses and checkpoint tensors in tests/data/training_reference.json.

How the reference was made: ``.venv/bin/python tests/data/record_training_reference.py`` (that
script's SETTINGS: seed 3, sparse, 16 robots, 256 decisions per epoch, 2 epochs, one torch
thread, a tiny network; it writes the losses logged per epoch and the sum, absolute sum and
first 6 values of every tensor of last.pt). It was last run on a clean export of commit 82af380
plus the change to 32 rejection draws per start/goal, committed together with the new JSON as
809cd2b; the JSON's "commit" entry says "82af380 + 32 rejection draws" (RECORDED_AT below). The
script is the same as at 809cd2b. Rerun it only when a change is meant to alter the training
numbers, update RECORDED_AT, and say so in the commit message.

Where it holds: CPU x86_64 with the torch 2.13.0 CPU build and this project's pinned torchrl
0.15.0 and tensordict 0.15.7 (pyproject.toml), one thread. The tolerances admit a different
float summation order (rtol=1e-5, atol=1e-6), not different math; bit-identical numbers are not
promised across CPUs or BLAS/oneDNN builds (another CPU's kernels may round differently, and
the 2 epochs can amplify that), nor on other torch versions or other architectures.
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
RECORDED_AT = "82af380 + 32 rejection draws"  # the JSON's "commit": see the docstring


def test_the_reference_is_the_recording_script_s_output():
    """The JSON says where it was recorded (what the docstring states) and holds the settings of
    record_training_reference.py as it is: the runs compared below are the recorded ones."""
    assert REFERENCE["commit"] == RECORDED_AT
    assert REFERENCE["settings"] == json.loads(json.dumps(record.SETTINGS))
    assert set(REFERENCE) == {"commit", "settings", *record.SETTINGS}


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
