"""afst-eval end to end with the DWA baseline (no checkpoint needed): tables, tasks, errors."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

import afst_rl
from afst_rl import kernel_pin
from afst_rl.evaluation.cli import main as eval_main

MAPS = Path(afst_rl.__file__).parent / "assets" / "maps"
ROOT = Path(__file__).resolve().parents[1]

FAST = ["dwa.v_samples=5", "dwa.w_samples=7", "threads=1", "figures=1"]


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_dwa_table_is_reproducible_with_a_row_per_scenario(tmp_path):
    args = ["method=dwa", "scenarios=[sparse,zigzag]", "episodes=3", "num_envs=3", *FAST]
    assert eval_main([*args, f"output_dir={tmp_path / 'a'}"]) == 0
    assert eval_main([*args, f"output_dir={tmp_path / 'b'}"]) == 0
    a, b = _rows(tmp_path / "a" / "results.csv"), _rows(tmp_path / "b" / "results.csv")
    assert [r["scenario"] for r in a] == ["sparse", "zigzag"]
    drop_wall_clock = [{k: v for k, v in r.items() if k != "planning_time"} for r in a + b]
    assert drop_wall_clock[:2] == drop_wall_clock[2:]  # planning time is wall-clock, the rest exact
    assert (tmp_path / "a" / "results.md").read_text().count("| dwa |") >= 7
    assert list((tmp_path / "a" / "figures").glob("*.png"))


@pytest.mark.parametrize("backend", ["sim", "robot"])
def test_label_names_the_policy_in_rows_tables_and_titles(tmp_path, backend):
    """label=NAME replaces the method's name in the rows and the table; the episodes are the
    same as without it."""
    args = ["method=dwa", "scenarios=[sparse]", "episodes=2", "num_envs=2", *FAST]
    if backend == "robot":  # faults off: a late decision (wall clock) would change the episode
        args += ["backend=robot", "robot.faults.preset=off", "max_sim_time=5"]
    assert eval_main([*args, "label=my-dwa", f"output_dir={tmp_path / 'named'}"]) == 0
    assert eval_main([*args, f"output_dir={tmp_path / 'plain'}"]) == 0
    named, plain = (
        _rows(tmp_path / "named" / "results.csv"),
        _rows(tmp_path / "plain" / "results.csv"),
    )
    assert [r["method"] for r in named] == ["my-dwa"] and [r["method"] for r in plain] == ["dwa"]
    skip = {"method", "planning_time", "wall_s", "planning_ms_per_decision"}
    skip |= {"compute_ms_per_decision"}  # wall clock
    assert [{k: v for k, v in r.items() if k not in skip} for r in named] == [
        {k: v for k, v in r.items() if k not in skip} for r in plain
    ]
    assert "| my-dwa |" in (tmp_path / "named" / "results.md").read_text()


@pytest.mark.parametrize("method", ["dwa", "afst"])  # the bare env, and the learned policies' one
def test_max_decisions_sets_the_episode_budget(tmp_path, method):
    """With a budget of 2 decisions every sparse episode collides or times out (none reaches
    its goal, several metres away, in two decisions); with the default budget some arrive, in
    more than 2 decisions."""
    args = [f"method={method}", "scenarios=[sparse]", "episodes=4", "num_envs=4", *FAST]
    assert eval_main([*args, "max_decisions=2", f"output_dir={tmp_path / 'short'}"]) == 0
    assert eval_main([*args, f"output_dir={tmp_path / 'default'}"]) == 0
    short = _rows(tmp_path / "short" / "results.csv")[0]
    default = _rows(tmp_path / "default" / "results.csv")[0]
    assert float(short["timeout_rate"]) + float(short["collision_rate"]) == 1.0
    assert float(default["success_rate"]) > 0 and float(default["decisions"]) > 2
    assert "max_decisions=2" in (tmp_path / "short" / "results.md").read_text().splitlines()[0]


@pytest.mark.parametrize(
    "method",
    ["method=dwa", f"method=go_dwa checkpoint={MAPS.parents[2] / 'checkpoints' / 'go_dwa.pt'}"],
)
def test_max_sim_time_times_out_by_simulated_time(tmp_path, method):
    """One simulated second is too little to reach a sparse goal metres away: every episode
    collides or times out, though 200 decisions (GO-DWA: sub-goals) are allowed."""
    args = [*method.split(), "scenarios=[sparse]", "episodes=4", "num_envs=4", *FAST]
    assert eval_main([*args, "max_sim_time=1.0", f"output_dir={tmp_path}"]) == 0
    row = _rows(tmp_path / "results.csv")[0]
    assert float(row["timeout_rate"]) + float(row["collision_rate"]) == 1.0
    assert "max_sim_time=1.0" in (tmp_path / "results.md").read_text().splitlines()[0]


def test_from_map_tasks_csv(tmp_path):
    tasks = tmp_path / "tasks.csv"
    tasks.write_text("x,y,yaw,goal_x,goal_y\n-2.0,-0.5,0.0,1.8,0.5\n-1.5,1.5,0.0,1.5,-1.5\n")
    yaml = MAPS / "turtlebot3_world.yaml"
    code = eval_main(
        [
            "method=dwa",
            "scenario=from_map",
            f"map={yaml}",
            f"tasks={tasks}",
            "episodes=2",
            "num_envs=2",
            *FAST,
            f"output_dir={tmp_path}",
        ]
    )
    assert code == 0
    rows = _rows(tmp_path / "results.csv")
    assert len(rows) == 1 and rows[0]["scenario"] == "from_map" and rows[0]["episodes"] == "2"


@pytest.mark.parametrize(
    "args, message",
    [
        (["method=foo"], "unknown method 'foo'"),
        (["method=afst", "checkpoint=/nonexistent/afst.pt"], "checkpoint not found"),
        (["method=camdrl", "checkpoint=null"], "pass checkpoint="),
        (["method=dwa", "scenario=from_map"], "needs map="),
        (["method=dwa", "scenario=from_map", "map=/nonexistent.yaml"], "not found"),
        (["method=dwa", "episodes=0"], "episodes must be a positive integer"),
        (["method=dwa", "max_decisions=0"], "max_decisions must be a positive integer"),
        (["method=dwa", "max_sim_time=-1"], "max_sim_time must be a positive, finite number"),
        (["method=dwa", "max_sim_time=soon"], "max_sim_time must be a number of seconds"),
        (["method=dwa", "max_sim_time=1" + "0" * 400], "max_sim_time must be a positive, finite"),
        (["method=dwa", "scenario=nowhere"], "unknown scenario"),
        (["method=dwa", "sample=maybe"], "sample must be true or false, got 'maybe'"),
        (["method=dwa", "sample=no"], "sample must be true or false, got 'no'"),
        (["method=dwa", "sample='false'"], "sample must be true or false, got 'false'"),
        (["method=dwa", "sample=1"], "sample must be true or false, got 1"),
        (["method=dwa", "precision=fp16"], "precision must be one of ('fp32', 'bf16', 'fp64')"),
        (["method=dwa", "label=''"], "label must be a non-empty name"),
        (["method=dwa", "label=a|b"], "label must be a non-empty name without '|'"),
        (["method=dwa", "label=7"], "label must be a non-empty name"),
        (["method=dwa", "label=../../escape"], "label must be a name, not a path"),
        (["method=dwa", "label=runs/afst"], "label must be a name, not a path"),
        (["method=dwa", r"label=runs\afst"], "label must be a name, not a path"),
        (["method=dwa", "label=."], "label must be a name, not a path"),
        (["method=dwa", "label=.."], "label must be a name, not a path"),
        (["method=dwa", "label=.hidden"], "label must be a name, not a path"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path, capsys, args, message):
    assert eval_main([*args, "scenarios=[sparse]", f"output_dir={tmp_path}"]) == 2
    assert message in capsys.readouterr().err


def test_start_inside_obstacle_is_a_clear_error(tmp_path, capsys):
    yaml = MAPS / "turtlebot3_world.yaml"
    code = eval_main(
        [
            "method=dwa",
            "scenario=from_map",
            f"map={yaml}",
            "start=[-2.4,-0.5,0]",
            "goal=[1.8,0.5]",
            "episodes=1",
            f"output_dir={tmp_path}",
        ]
    )
    assert code == 2
    assert "start" in capsys.readouterr().err


@pytest.mark.parametrize("backend", ["sim", "robot"])
def test_crowd_reaches_the_env(tmp_path, monkeypatch, backend):
    """afst-eval's crowd= becomes the env's crowd (a count or a mapping, both backends); null
    leaves each scenario its own (8 people in dynamic, none in sparse)."""
    from afst_rl.envs import navigation

    seen = []
    init = navigation.NavigationEnv.__init__

    def spy(self, *args, **kwargs):
        init(self, *args, **kwargs)
        seen.append((self.scenario.name, self.crowd.count, self.crowd.speed))

    monkeypatch.setattr(navigation.NavigationEnv, "__init__", spy)
    args = ["method=dwa", "episodes=1", "num_envs=1", *FAST, f"backend={backend}"]
    crowd = "crowd={count: 3, speed: [0.5, 1.0]}"
    assert eval_main([*args, "scenarios=[sparse]", crowd, f"output_dir={tmp_path / 'a'}"]) == 0
    assert eval_main([*args, "scenarios=[sparse,dynamic]", f"output_dir={tmp_path / 'b'}"]) == 0
    counts = {(name, count, speed) for name, count, speed in seen}
    assert ("sparse", 3, (0.5, 1.0)) in counts and ("dynamic", 8, (0.3, 1.2)) in counts
    assert {c for name, c, _ in seen if name == "sparse"} == {3, 0}


def test_the_shipped_afst_evaluation_is_reproduced(tmp_path):
    """afst-eval of checkpoints/afst.pt on sparse and dense (500 test episodes each), run as a
    user runs it (the console entry, in a fresh process that pins ATen's kernels before torch
    loads), gives the shipped checkpoints/afst.eval.csv: every column but the wall-clock
    planning time, to the last digit, on any x86-64 CPU with AVX2 (its fp64 policy forward
    and the AVX2 kernels: docs/reproducibility.md). The simulator without people is the one
    it was."""
    env = {k: v for k, v in os.environ.items() if k != kernel_pin.VARIABLE}  # the entry's pin
    args = ["scenarios=[sparse,dense]", "episodes=500", "figures=0", f"output_dir={tmp_path}"]
    entry = "import sys; from afst_rl.cli import evaluate; sys.argv[0] = 'afst-eval'; evaluate()"
    done = subprocess.run(
        [sys.executable, "-c", entry, *args], env=env, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "policy forward fp64: episodes do not depend on the CPU" in done.stderr
    shipped = {r["scenario"]: r for r in _rows(ROOT / "checkpoints" / "afst.eval.csv")}
    for row in _rows(tmp_path / "results.csv"):
        expected = shipped[row["scenario"]]
        assert {k: v for k, v in row.items() if k != "planning_time"} == {
            k: v for k, v in expected.items() if k != "planning_time"
        }


def test_a_path_as_label_is_refused_before_hydra_makes_any_folder(tmp_path, monkeypatch, capsys):
    """Hydra makes the run folder (and its cli.log) before the job runs: a label that is a
    path is refused before that, so nothing is written outside outputs/eval."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert eval_main(["method=dwa", "episodes=1", "label=../../escape"]) == 2
    assert "label must be a name, not a path" in capsys.readouterr().err
    assert list(tmp_path.rglob("*")) == [work]  # no folder, no cli.log anywhere
