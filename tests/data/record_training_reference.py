"""Record a fixed-seed 2-epoch training run of PPO (AFST) and SDDQN: per-epoch losses and
statistics of every checkpoint tensor, written to tests/data/training_reference.json.

    .venv/bin/python tests/data/record_training_reference.py

tests/test_training_reference.py runs the same two epochs and compares with the recorded numbers.
Rerun this script only when a change is meant to alter the training numbers, and say so in the
commit message.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

REFERENCE = Path(__file__).with_name("training_reference.json")
NET = {"channels": [4, 4], "hidden": 16, "goal_hidden": 8, "map_size": 48}
COMMON = dict(
    seed=3,
    scenario="sparse",
    num_envs=16,
    frames_per_batch=256,
    total_frames=512,  # 2 epochs
    eval_every=1000,  # no validation
    checkpoint_every=1000,
    progress=False,
    threads=1,
    network=NET,
)
SETTINGS = {
    "ppo": dict(COMMON, method="afst", minibatch_size=128),
    "sddqn": dict(
        COMMON,
        method="sddqn",
        algorithm="dqn",
        action={"kind": "discrete"},
        gamma=0.975,
        replay_size=1024,
        batch_size=128,  # learning starts once the buffer holds 4 batches: in epoch 2
        updates_per_batch=4,
    ),
}
LOSSES = {
    "ppo": ("policy_loss", "value_loss", "grad_norm", "log_std"),
    "sddqn": ("loss", "epsilon"),
}
HEAD = 6  # leading elements kept of each tensor


def _train(settings: dict) -> None:
    try:  # one trainer per algorithm (issue 12)
        from afst_rl.training.train import config_from_dict, train
    except ImportError:  # before issue 12: one TrainConfig for both algorithms
        from afst_rl.training.ppo import TrainConfig, train

        config_from_dict = TrainConfig.from_dict
    train(config_from_dict(settings))


def _flat_tensors(tree, prefix: str = "") -> dict[str, torch.Tensor]:
    out = {}
    items = tree.items() if isinstance(tree, dict) else enumerate(tree)
    for k, v in items:
        name = f"{prefix}{k}"
        if isinstance(v, torch.Tensor):
            out[name] = v
        elif isinstance(v, (dict, list, tuple)):
            out.update(_flat_tensors(v, name + "."))
    return out


def run_reference(name: str, run_dir: str | Path) -> dict:
    """Train ``SETTINGS[name]`` in ``run_dir``; per-epoch losses and checkpoint-tensor statistics."""
    run_dir = Path(run_dir)
    _train(dict(SETTINGS[name], run_dir=str(run_dir)))
    scalars = next((run_dir / "logs").rglob("scalars"))
    losses = {}
    for key in LOSSES[name]:
        with (scalars / f"{key}.csv").open() as f:
            losses[key] = [float(row[1]) for row in csv.reader(f)]
    ckpt = torch.load(run_dir / "last.pt", map_location="cpu", weights_only=True)
    tensors = {}
    for key, t in sorted(
        _flat_tensors({k: ckpt[k] for k in ckpt if k.endswith(("policy", "value", "opt"))}).items()
    ):
        t64 = t.detach().double().reshape(-1)
        tensors[key] = {
            "shape": list(t.shape),
            "sum": float(t64.sum()),
            "abs_sum": float(t64.abs().sum()),
            "head": t64[:HEAD].tolist(),
        }
    return {
        "counters": ckpt["counters"] | {"wall_time": None},
        "losses": losses,
        "tensors": tensors,
    }


def main() -> int:
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    record = {"commit": commit, "settings": SETTINGS}
    for name in SETTINGS:
        with tempfile.TemporaryDirectory() as tmp:
            record[name] = run_reference(name, tmp)
    REFERENCE.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {REFERENCE} (commit {commit})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
