"""experiments/escape_table.py: how a row of the evidence table is read."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "escape_table.py"
spec = importlib.util.spec_from_file_location("escape_table", SCRIPT)
table = importlib.util.module_from_spec(spec)
spec.loader.exec_module(table)


def test_rows_with_commas_and_equals_in_the_label():
    row = table.parse_row("R8 control, 10+10 (a=b)=runs/x/last.pt,sample,cap=8")
    assert row == {
        "label": "R8 control, 10+10 (a=b)",
        "checkpoint": "runs/x/last.pt",
        "sample": True,
        "cap": 8.0,
    }
    assert table.parse_row("plain=ckpt.pt") == {
        "label": "plain",
        "checkpoint": "ckpt.pt",
        "sample": False,
        "cap": None,
    }


def test_bad_rows_say_what_is_wrong():
    with pytest.raises(SystemExit, match="expected label=checkpoint"):
        table.parse_row("no checkpoint here")
    with pytest.raises(SystemExit, match="unknown option 'fast'"):
        table.parse_row("label=ckpt.pt,fast")
