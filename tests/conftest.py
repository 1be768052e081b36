"""Fixtures shared by the test modules."""

from __future__ import annotations

import os
import sys

# The suite starts subprocesses and collector workers beside its own threads, which must not
# spin meanwhile; set before afst_rl (and torch) load (afst_rl/wait_policy.py).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pytest  # noqa: E402

from afst_rl.training.cli import main as train_main  # noqa: E402


@pytest.fixture
def cli(monkeypatch, tmp_path, capsys):
    """afst-train in a scratch working directory: returns (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["afst-train"])
    monkeypatch.chdir(tmp_path)

    def run(*args: str):
        capsys.readouterr()
        rc = train_main(list(args))
        out = capsys.readouterr()
        return rc, out.out, out.err

    return run
