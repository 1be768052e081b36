"""Fixtures shared by the test modules."""

from __future__ import annotations

import sys

import pytest

from afst_rl.training.cli import main as train_main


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
