"""Every console entry point reports bad input as one ``error: ...`` line and exit status 2
(issue 24): a missing, truncated or foreign checkpoint, an unknown scenario, a bad size."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch

from afst_rl import cli
from afst_rl.evaluation.cli import main as eval_main
from afst_rl.training.cli import main as train_main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bad_checkpoints(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bad")
    truncated = folder / "truncated.pt"
    truncated.write_bytes((ROOT / "checkpoints" / "afst.pt").read_bytes()[:4000])
    foreign = folder / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    return {"missing": folder / "missing.pt", "truncated": truncated, "foreign": foreign}


def _run(entry, argv: list[str], monkeypatch, capsys, tmp_path) -> tuple[int, str]:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [entry.__name__, *argv])
    capsys.readouterr()
    try:
        code = entry(argv) if entry not in (cli.export,) else entry()
    except SystemExit as exit_:
        code = exit_.code
    return code, capsys.readouterr().err


ENTRIES = {
    "afst-export": (cli.export, lambda ck: [f"checkpoint={ck}", "verify=0", "runs=0"]),
    "afst-render": (cli.render, lambda ck: ["--checkpoint", str(ck)]),
    "afst-demo": (cli.demo, lambda ck: ["--checkpoint", str(ck)]),
    "afst-eval": (eval_main, lambda ck: [f"checkpoint={ck}", "episodes=1", "scenarios=[sparse]"]),
    "afst-train": (train_main, lambda ck: [f"resume={ck}", "hydra.run.dir=forked"]),
}


@pytest.mark.parametrize("kind", ["missing", "truncated", "foreign"])
@pytest.mark.parametrize("name", sorted(ENTRIES))
def test_bad_checkpoint_is_one_error_line(
    name, kind, bad_checkpoints, monkeypatch, capsys, tmp_path
):
    entry, argv = ENTRIES[name]
    code, err = _run(entry, argv(bad_checkpoints[kind]), monkeypatch, capsys, tmp_path)
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert str(bad_checkpoints[kind].name) in lines[0]


def test_exporting_an_sddqn_checkpoint_is_one_error_line(monkeypatch, capsys, tmp_path):
    argv = [f"checkpoint={ROOT / 'checkpoints' / 'sddqn.pt'}", "verify=0", "runs=0"]
    code, err = _run(cli.export, argv, monkeypatch, capsys, tmp_path)
    assert code == 2 and err.startswith("error: ") and "only Gaussian actors" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "entry, argv, message",
    [
        (cli.bench, ["--scenario", "nosuch", "--sizes", "2", "--seconds", "0.1"], "nosuch"),
        (cli.render, ["--scenario", "nosuch"], "nosuch"),
        (cli.render, ["--map", "no/such/map.yaml"], "no/such/map.yaml"),
        (cli.scenarios, ["--episodes", "0"], "--episodes must be >= 1"),
        (cli.bench, ["--sizes", "0"], "--sizes must be >= 1"),
        (cli.bench, ["--precision", "bf16"], "--precision applies only with --train"),
    ],
)
def test_bad_arguments_are_one_error_line(entry, argv, message, monkeypatch, capsys, tmp_path):
    code, err = _run(entry, argv, monkeypatch, capsys, tmp_path)
    assert code == 2 and "Traceback" not in err and message in err, err
    assert sum(ln.startswith(("error:", "afst-", "usage:")) for ln in err.splitlines()) <= 2
