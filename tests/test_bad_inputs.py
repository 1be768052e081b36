"""Bad inputs get a clear error (issue 9): tasks CSV problems name the file, the row and the
column; wrong action shapes say what an action is; afst-eval checks every scenario before any
episode runs and says whether it wrote figures; the gymnasium env refuses num_envs."""

from __future__ import annotations

import sys

import gymnasium
import numpy as np
import pytest
import torch

from afst_rl.envs import GYM_ID, NavigationEnv
from afst_rl.evaluation.cli import load_tasks
from afst_rl.evaluation.cli import main as eval_main
from afst_rl.training.factory import ActionConfig, make_env

MAP = "afst_rl/assets/maps/turtlebot3_world.yaml"
HEADER = "x,y,yaw,goal_x,goal_y\n"
GOOD = "-2.0,-0.5,0.0,1.8,0.5\n"


# ------------------------------------------------------------------------------ tasks CSV
@pytest.mark.parametrize(
    "rows, match",
    [
        (GOOD + "-2.0,-0.5,,1.8,0.5\n", r"row 2 \(line 3\), column 'yaw': missing value"),
        (GOOD + "-2.0,-0.5\n", r"row 2 \(line 3\), column 'yaw': missing value"),
        ("-2.0,-0.5,nan,1.8,0.5\n", r"row 1 \(line 2\), column 'yaw': 'nan' is not a finite"),
        (GOOD + "-2.0,inf,0,1.8,0.5\n", r"row 2 \(line 3\), column 'y': 'inf' is not a finite"),
        ("-2.0,-0.5,0.0,east,0.5\n", r"row 1 \(line 2\), column 'goal_x': 'east' is not a number"),
        ("", "has a header but no task rows"),
        ("\n \n", "has a header but no task rows"),
    ],
)
def test_tasks_csv_errors_name_the_file_row_and_column(tmp_path, rows, match):
    path = tmp_path / "tasks.csv"
    path.write_text(HEADER + rows)
    with pytest.raises(ValueError, match=match) as err:
        load_tasks(path)
    assert f"'{path}'" in str(err.value)


def test_tasks_csv_without_a_header_or_a_column(tmp_path):
    path = tmp_path / "tasks.csv"
    path.write_text(GOOD)
    with pytest.raises(ValueError, match=r"must be a header .* lacks \['x', 'y', 'yaw'"):
        load_tasks(path)
    path.write_text("x,y,goal_x,goal_y\n1,2,3,4\n")
    with pytest.raises(ValueError, match=r"lacks \['yaw'\]"):
        load_tasks(path)
    path.write_text("")
    with pytest.raises(ValueError, match="must be a header"):
        load_tasks(path)


def test_tasks_csv_columns_in_any_order_extra_ones_ignored(tmp_path):
    path = tmp_path / "tasks.csv"
    path.write_text("name,goal_y,goal_x,yaw,y,x\na,0.5,1.8,0.0,-0.5,-2.0\nb,1,2,3,4,5\n")
    np.testing.assert_array_equal(load_tasks(path), [[-2.0, -0.5, 0.0, 1.8, 0.5], [5, 4, 3, 2, 1]])


def _eval(monkeypatch, capsys, *args: str):
    monkeypatch.setattr(sys, "argv", ["afst-eval"])
    capsys.readouterr()
    rc = eval_main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_tasks_csv_error_through_afst_eval(tmp_path, monkeypatch, capsys):
    path = tmp_path / "tasks.csv"
    path.write_text(HEADER + GOOD + "-2.0,-0.5,nan,1.8,0.5\n")
    rc, _, err = _eval(
        monkeypatch,
        capsys,
        "method=dwa",
        "scenario=from_map",
        f"map={MAP}",
        f"tasks={path}",
        "episodes=2",
        f"output_dir={tmp_path / 'out'}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    )
    assert rc == 2 and "Traceback" not in err
    assert "row 2 (line 3), column 'yaw': 'nan' is not a finite number" in err


@pytest.mark.parametrize(
    "task, match",
    [
        ("-2.0,-0.5,0.0,-2.0,-0.5\n", r"task 1 \(row 2\): the start .* is 0.00 m from the goal"),
        ("-2.0,-0.5,0.0,-1.8,-0.5\n", "0.20 m from the goal .* within the 0.3 m arrival radius"),
    ],
)
def test_task_that_starts_at_its_goal_is_refused_with_its_row(
    tmp_path, monkeypatch, capsys, task, match
):
    import re

    path = tmp_path / "tasks.csv"
    path.write_text(HEADER + GOOD + task)
    rc, _, err = _eval(
        monkeypatch,
        capsys,
        "method=dwa",
        "scenario=from_map",
        f"map={MAP}",
        f"tasks={path}",
        "episodes=2",
        f"output_dir={tmp_path / 'out'}",
    )
    assert rc == 2 and "Traceback" not in err and re.search(match, err), err


def test_start_and_goal_with_tasks_are_refused(tmp_path, monkeypatch, capsys):
    path = tmp_path / "tasks.csv"
    path.write_text(HEADER + GOOD)
    rc, _, err = _eval(
        monkeypatch,
        capsys,
        "method=dwa",
        "scenario=from_map",
        f"map={MAP}",
        f"tasks={path}",
        "start=[-2.0,-0.5,0]",
        "goal=[1.8,0.5]",
        "episodes=2",
        f"output_dir={tmp_path / 'out'}",
    )
    assert rc == 2 and "either tasks= (a file of start/goal rows) or start= and goal=" in err


# ------------------------------------------------------------------------------ afst-eval
def test_every_scenario_is_checked_before_any_episode_runs(tmp_path, monkeypatch, capsys):
    import afst_rl.episodes

    def no_episodes(*args, **kwargs):
        raise AssertionError("an episode ran before the scenarios were checked")

    monkeypatch.setattr(afst_rl.episodes, "run_episodes", no_episodes)
    rc, _, err = _eval(
        monkeypatch,
        capsys,
        "method=dwa",
        "scenarios=[sparse,nosuch]",
        "episodes=2",
        f"output_dir={tmp_path / 'out'}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    )
    assert rc == 2 and "nosuch" in err and "Traceback" not in err
    assert not (tmp_path / "out" / "results.csv").exists()


@pytest.mark.parametrize("figures", [0, 1])
def test_figures_are_reported_as_written(tmp_path, monkeypatch, capsys, figures):
    out = tmp_path / "out"
    rc, stdout, err = _eval(
        monkeypatch,
        capsys,
        "method=afst",
        "scenarios=[sparse]",
        "episodes=1",
        "num_envs=1",
        f"figures={figures}",
        f"output_dir={out}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    )
    assert rc == 0, err
    pngs = sorted((out / "figures").glob("*.png")) if (out / "figures").exists() else []
    assert len(pngs) == figures
    if figures:
        assert f"and 1 figures in {out / 'figures'}" in stdout
    else:
        assert "(no figures)" in stdout and "figures in" not in stdout


def test_negative_figures_is_refused(tmp_path, monkeypatch, capsys):
    rc, _, err = _eval(
        monkeypatch, capsys, "method=dwa", "figures=-1", f"hydra.run.dir={tmp_path / 'h'}"
    )
    assert rc == 2 and "figures must be a non-negative integer, got -1" in err


# ------------------------------------------------------------------------------ action shapes
@pytest.mark.parametrize("shape", [(4, 2), (4, 4), (4, 1, 3)])
def test_wrong_base_action_shape_says_what_an_action_is(shape):
    env = NavigationEnv("sparse", num_envs=4)
    td = env.reset()
    td.set("action", torch.zeros(shape))
    with pytest.raises(ValueError) as err:
        env.step(td)
    message = str(err.value)
    assert "(v, ω, d) per robot" in message and "shape (4, 3)" in message
    assert f"got shape {shape}" in message and "TPSpaceAction" in message


@pytest.mark.parametrize(
    "kind, raw, good, bad",
    [
        ("tp", "(v_raw, ω_raw)", (4, 2), (4, 3)),
        ("tp", "(v_raw, ω_raw)", (4, 2), (4, 2, 2)),
        ("fixed", "(v_raw, ω_raw)", (4, 2), (4, 1)),
        ("direct3d", "(v_raw, ω_raw, d_raw)", (4, 3), (4, 2)),
    ],
)
def test_wrong_policy_action_shape_names_the_transform_and_the_raw_action(kind, raw, good, bad):
    env = make_env("sparse", num_envs=4, action=ActionConfig(kind=kind), track_return=False)
    td = env.reset()
    env.step(td.clone().set("action", torch.zeros(good)))  # the right shape steps
    with pytest.raises(ValueError) as err:
        env.step(td.set("action", torch.zeros(bad)))
    message = str(err.value)
    transform = type(env.transform[0]).__name__
    assert f"behind {transform} an action is the policy's raw {raw}" in message
    assert f"shape {good}" in message and f"got shape {bad}" in message
    assert "(v, ω, d)" in message


@pytest.mark.parametrize("action", [[0.3, 0.1], [0.3, 0.1, 0.4, 0.0], [[0.3, 0.1, 0.4]] * 2])
def test_gymnasium_wrong_action_shape(action):
    env = gymnasium.make(GYM_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(v, ω, d\) per robot") as err:
        env.step(action)
    assert f"got shape (1, {', '.join(map(str, np.shape(action)))})" in str(err.value)
    env.step([0.3, 0.1, 0.4])  # the right one still steps


def test_gymnasium_make_refuses_num_envs():
    with pytest.raises(
        ValueError, match=r"one robot.*make_vec\('afst_rl/Navigation-v0', num_envs=N\)"
    ):
        gymnasium.make(GYM_ID, num_envs=8)
    assert gymnasium.make(GYM_ID, num_envs=1).unwrapped.core.num_envs == 1


def test_gymnasium_vector_env_wrong_action_shape():
    env = gymnasium.make_vec(GYM_ID, num_envs=2)
    env.reset(seed=0)
    with pytest.raises(
        ValueError, match=r"\(v, ω, d\) per robot.*shape \(2, 3\).*got shape \(2, 2\)"
    ):
        env.step(np.zeros((2, 2)))
