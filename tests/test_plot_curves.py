"""experiments/plot_curves.py: label=run_dir where both may contain "="."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "plot_curves.py"
spec = importlib.util.spec_from_file_location("plot_curves", SCRIPT)
plot_curves = importlib.util.module_from_spec(spec)
spec.loader.exec_module(plot_curves)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise SystemExit(message)


def test_the_split_is_the_one_that_names_a_folder(tmp_path):
    job = tmp_path / "multirun" / "method=camdrl,seed=1"  # a sweep's job folder
    job.mkdir(parents=True)
    p = _Parser()
    assert plot_curves.split_run(p, f"capacity: network=mid={job}") == (
        "capacity: network=mid",
        str(job),
    )
    assert plot_curves.split_run(p, f"camdrl={job}") == ("camdrl", str(job))
    assert plot_curves.split_run(p, "a=no/such") == ("a", "no/such")  # the error comes later
    with pytest.raises(SystemExit, match="expected label=run_dir"):
        plot_curves.split_run(p, "no_label")
