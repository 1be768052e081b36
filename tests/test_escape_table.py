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


def test_the_average_is_over_the_papers_five():
    """spiral_narrow sits beside the paper's five scenarios and stays out of the average."""
    sr = {"sparse": 1.0, "dense": 0.5, "spiral": 0.2, "zigzag": 0.3, "hybrid": 0.0}
    row = {"label": "r", "sample": False, "cap": None, "frames": 1e6, "at_cap": 0.0}
    row |= {"sr": {**sr, "spiral_narrow": 0.9}, "median_trap": 0.1, "median_open": 0.2}
    text = table.markdown([row], 10, 10000)
    cells = text.splitlines()[-1].split(" | ")
    assert cells[4:11] == ["1.000", "0.500", "0.200", "0.300", "0.000", "0.900", "0.400"]
    assert "not the paper's" in text


def _row(label, sparse):
    sr = {"sparse": sparse, "dense": 0.5, "spiral": 0.2, "zigzag": 0.3, "hybrid": 0.0}
    row = {"label": label, "sample": False, "cap": None, "frames": 1e6, "at_cap": 0.0}
    return row | {"sr": {**sr, "spiral_narrow": 0.9}, "median_trap": 0.1, "median_open": 0.2}


def test_append_adds_rows_to_a_table_of_the_same_settings(tmp_path):
    out = tmp_path / "evidence.md"
    first = table.markdown([_row("a", 1.0)], 100, 10000)
    added = table.append_rows(first, table.markdown([_row("b", 0.8)], 100, 10000), out)
    assert added == table.markdown([_row("a", 1.0), _row("b", 0.8)], 100, 10000)


def test_append_refuses_a_table_of_other_settings(tmp_path):
    out = tmp_path / "evidence.md"
    first = table.markdown([_row("a", 1.0)], 100, 10000)
    for other in (
        table.markdown([_row("b", 0.8)], 200, 10000),  # other episodes
        table.markdown([_row("b", 0.8)], 100, 100000),  # other seed
        table.markdown([_row("b", 0.8)], 100, 10000, ("sparse", "dense")),  # other scenarios
        # the CPU-independent fp64 forward beside the fp32 rows of an older table
        table.markdown([_row("b", 0.8)], 100, 10000, table.SCENARIOS, "fp64"),
    ):
        with pytest.raises(SystemExit, match="a table of other settings"):
            table.append_rows(first, other, out)


def test_append_skips_blank_lines_and_refuses_text_after_the_table(tmp_path):
    out = tmp_path / "evidence.md"
    first = table.markdown([_row("a", 1.0)], 100, 10000)
    new = table.markdown([_row("b", 0.8)], 100, 10000)
    both = table.markdown([_row("a", 1.0), _row("b", 0.8)], 100, 10000)
    assert table.append_rows(first + "\n\n", new, out) == both
    with pytest.raises(SystemExit, match="has text after its table"):
        table.append_rows(first + "\nA note.\n", new, out)
