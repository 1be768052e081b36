"""Issue 10's job: resume=auto, a resumable ``afst-train -m +experiment=reproduce`` sweep (one
folder per job), early stopping on validation SR (patience), the reproduction's mean over seeds,
evaluation cache (per scenario, and the narrow spiral's relabel of issue 23) and claims
(afst_rl.evaluation.reproduction and .claims), and the driver experiments/reproduce.py end to
end, on tiny budgets and hand-made tables."""

from __future__ import annotations

import json
import math
import os
import runpy
from pathlib import Path

import hydra
import numpy as np
import pytest
from tiny_runs import TINY_ARGS, tiny_config

from afst_rl.checkpoint import load_checkpoint
from afst_rl.episodes import EvalSummary
from afst_rl.evaluation import reproduction
from afst_rl.evaluation.claims import check_claims, claim_c1, target_average
from afst_rl.evaluation.curves import plot_training_curves, seed_mean_curve, training_log
from afst_rl.evaluation.reproduction import (
    EVALUATED,
    NARROW,
    SCENARIOS,
    SPIRAL,
    TABLE2,
    Budget,
    Job,
    Result,
    aggregate,
    cached_rows,
    relabel_narrow,
    table_of,
    write_table,
)
from afst_rl.evaluation.tables import COLUMNS, markdown_table, mean_over_seeds, read_csv, write_csv
from afst_rl.training import loop
from afst_rl.training.cli import CONF_DIR, config_from_hydra
from afst_rl.training.dqn import DQNConfig
from afst_rl.training.ppo import PPOConfig
from afst_rl.training.train import train

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "reproduce.py"
PPO_ONLY = set(PPOConfig.__dataclass_fields__) - set(DQNConfig.__dataclass_fields__)
SDDQN_ARGS = [a for a in TINY_ARGS if a.split("=")[0] not in PPO_ONLY] + [
    "replay_size=1024",
    "batch_size=16",  # updates from the first 64 decisions on (4 x batch_size)
]


@pytest.fixture(scope="module")
def script() -> dict:
    """The driver's globals (main, evaluate): patch them with ``monkeypatch.setitem``."""
    return runpy.run_path(str(SCRIPT), run_name="reproduce")["main"].__globals__


def _counters(path: Path) -> dict:
    return load_checkpoint(path)["counters"]


def _steps(run: Path, name: str = "frames") -> list[int]:
    lines = (run / "logs" / "train" / "scalars" / f"{name}.csv").read_text().splitlines()
    return [int(line.split(",")[0]) for line in lines]


# ------------------------------------------------------------------------------ resume=auto
def test_resume_auto_starts_fresh_then_continues_and_a_finished_run_is_a_no_op(tmp_path, cli):
    run = tmp_path / "job"
    args = [*TINY_ARGS, "resume=auto", f"hydra.run.dir={run}"]
    rc, out, err = cli(*args, "total_frames=128")
    assert rc == 0, err
    assert "resume=auto: no last.pt" in out and "a fresh run" in out
    assert _counters(run / "last.pt")["epoch"] == 2
    assert json.loads((run / "config.json").read_text())["resume"] is None

    rc, out, err = cli(*args, "total_frames=256")
    assert rc == 0, err
    assert f"resuming {run / 'last.pt'} (epoch 2, 128 decisions)" in out
    assert "total_frames: 128 -> 256" in out
    counters = _counters(run / "last.pt")
    assert (counters["epoch"], counters["frames"]) == (4, 256)  # continued, not restarted
    assert _steps(run) == [64, 128, 192, 256]
    assert json.loads((run / "config.json").read_text())["resume"] == str(run / "last.pt")

    before = (run / "last.pt").read_bytes(), (run / "config.json").read_text()
    rc, out, err = cli(*args, "total_frames=256")
    assert rc == 0, err
    assert "is finished (256 decisions trained, total_frames=256); nothing to train" in out
    assert "resuming" not in out and "done:" not in out
    assert ((run / "last.pt").read_bytes(), (run / "config.json").read_text()) == before


def test_resume_auto_reruns_a_forks_command_and_refuses_another_start(tmp_path, cli):
    """A fork's command (init_from= with resume=auto, as +experiment=reproduce sets) run again
    continues the fork from its last.pt, not from the start's weights; the same folder with
    another init_from= is refused; resume= a checkpoint together with init_from= still is."""
    start = tmp_path / "start"
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", f"hydra.run.dir={start}")
    assert rc == 0, err
    fork = tmp_path / "fork"
    args = [*TINY_ARGS, "resume=auto", f"init_from={start / 'last.pt'}", f"hydra.run.dir={fork}"]
    rc, _, err = cli(*args, "total_frames=128")
    assert rc == 0, err
    rc, out, err = cli(*args, "total_frames=256")
    assert rc == 0, err
    assert "(not loaded again)" in out and "total_frames: 128 -> 256" in out
    counters = _counters(fork / "last.pt")
    assert (counters["epoch"], counters["frames"]) == (4, 256)
    assert _steps(fork) == [64, 128, 192, 256]  # continued, not restarted

    other = [a.replace(str(start / "last.pt"), str(fork / "best.pt")) for a in args]
    rc, _, err = cli(*other, "total_frames=512")
    assert rc == 2 and f"started from init_from={start / 'last.pt'}" in err, err
    assert _counters(fork / "last.pt")["frames"] == 256
    rc, _, err = cli(f"resume={fork / 'last.pt'}", f"init_from={start / 'last.pt'}")
    assert rc == 2 and "give one of them" in err, err


def test_resume_auto_for_a_start_killed_before_its_first_checkpoint(tmp_path, cli):
    """No last.pt: a fresh run, and the killed start's scalars are not appended to."""
    run = tmp_path / "job"
    (run / "logs" / "train" / "scalars").mkdir(parents=True)
    (run / "logs" / "train" / "scalars" / "frames.csv").write_text("64,64.0\n")
    rc, _, err = cli(*TINY_ARGS, "resume=auto", "total_frames=128", f"hydra.run.dir={run}")
    assert rc == 0, err
    assert _steps(run) == [64, 128]


# ------------------------------------------------------------------------------ the sweep
def _compose(*overrides: str):
    with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra.compose("train", overrides=list(overrides))


def test_experiment_is_the_shared_recipe_and_sddqn_drops_its_ppo_keys(tmp_path):
    afst = config_from_hydra(_compose("+experiment=reproduce"), str(tmp_path / "a"))
    assert (afst.total_frames, afst.policy_iters, afst.value_iters) == (2_000_000, 10, 10)
    assert (afst.eval_every, afst.max_wall_time, afst.resume) == (10, None, None)
    go_dwa = _compose("+experiment=reproduce", "method=go_dwa", "patience=10")
    go_dwa = config_from_hydra(go_dwa, str(tmp_path / "g"))
    assert (go_dwa.num_envs, go_dwa.frames_per_batch, go_dwa.patience) == (64, 2048, 10)
    overrides = ["+experiment=reproduce", "method=sddqn"]
    dqn = config_from_hydra(_compose(*overrides), str(tmp_path / "d"), overrides)
    assert type(dqn) is DQNConfig and not hasattr(dqn, "policy_iters")
    assert (dqn.total_frames, dqn.frames_per_batch, dqn.eval_every) == (2_000_000, 1024, 10)
    with pytest.raises(ValueError, match=r"\['policy_iters'\] do not apply to algorithm='dqn'"):
        overrides.append("policy_iters=5")
        config_from_hydra(_compose(*overrides), str(tmp_path / "d"), overrides)


def test_sddqn_job_of_the_experiment_resumes(tmp_path, cli):
    """A resume brings the experiment's PPO keys again; they are dropped for SDDQN too."""
    args = ["+experiment=reproduce", "method=sddqn", *SDDQN_ARGS, f"hydra.run.dir={tmp_path / 'q'}"]
    rc, _, err = cli(*args, "total_frames=64")
    assert rc == 0, err
    rc, out, err = cli(*args, "total_frames=128")
    assert rc == 0, err
    assert "resuming" in out and "policy_iters" not in out
    assert _counters(tmp_path / "q" / "last.pt")["frames"] == 128


def test_sweep_jobs_get_their_own_folders_and_a_killed_sweep_resumes(tmp_path, cli, monkeypatch):
    sweep = ["-m", "+experiment=reproduce", "seed=0,1", *TINY_ARGS, "total_frames=192"]
    real = loop.end_epoch  # the epoch skeleton every trainer runs (training/loop.py)

    def killed_in_seed_1(cfg, policy, counters, *rest):
        stop = real(cfg, policy, counters, *rest)
        if cfg.seed == 1 and counters["epoch"] == 2:  # after epoch 2's last.pt
            raise KeyboardInterrupt
        return stop

    with monkeypatch.context() as m:
        m.setattr(loop, "end_epoch", killed_in_seed_1)
        rc, _, err = cli(*sweep)  # Ctrl-C: one line, exit status 130, the sweep stops
    assert rc == 130 and "Traceback" not in err, err
    root = tmp_path / "multirun" / "reproduce"
    jobs = sorted(p for p in root.iterdir() if p.is_dir())
    assert len(jobs) == 2
    first, second = jobs
    assert "seed=0" in first.name.split(",")
    assert first.name.replace("seed=0", "seed=1") == second.name  # only the seed differs
    for part in ("experiment", "threads", "progress", "resume"):
        assert part not in first.name
    assert _counters(first / "last.pt")["frames"] == 192
    assert _counters(second / "last.pt")["frames"] == 128
    finished = (first / "last.pt").read_bytes()
    assert (
        f"afst-train: interrupted at epoch 2; {second / 'last.pt'} holds epoch 2; continue with "
        f"afst-train resume={second / 'last.pt'}; or rerun the sweep with resume=auto"
    ) in err.splitlines()

    rc, out, err = cli(*sweep)  # the same command again
    assert rc == 0, err
    assert f"{first / 'last.pt'} is finished" in out
    assert f"resuming {second / 'last.pt'} (epoch 2, 128 decisions)" in out
    assert (first / "last.pt").read_bytes() == finished
    counters = _counters(second / "last.pt")
    assert (counters["epoch"], counters["frames"]) == (3, 192)
    assert _steps(second) == [64, 128, 192]
    assert json.loads((second / "config.json").read_text())["seed"] == 1

    rc, out, err = cli(*sweep, "resume=auto")  # spelling out the experiment's resume=auto
    assert rc == 0, err
    assert sorted(p for p in root.iterdir() if p.is_dir()) == jobs  # no new folder
    assert f"{first / 'last.pt'} is finished" in out and f"{second / 'last.pt'} is finished" in out


# ------------------------------------------------------------------------------ patience
def _validation(monkeypatch, rates: list[float]) -> list[float]:
    """Validation returns these success rates in turn; returns the list (consumed as used)."""
    queue = list(rates)

    def fake(cfg, policy):
        sr = queue.pop(0)
        return EvalSummary(4, sr, 1 - sr, 0.0, math.nan, math.nan, math.nan, 0.0)

    monkeypatch.setattr("afst_rl.training.run.evaluate_validation", fake)
    return queue


def test_patience_stops_after_that_many_validations_without_a_new_best(
    tmp_path, monkeypatch, capsys
):
    run = tmp_path / "r"
    # best: 0.2 (epoch 1), 0.5 (epoch 2); then 0.5 and 0.4 are no new best -> stop at epoch 4
    queue = _validation(monkeypatch, [0.2, 0.5, 0.5, 0.4, 0.45, 0.3, 0.2, 0.1])
    cfg = dict(total_frames=64 * 10, eval_every=1, checkpoint_every=1000)
    train(tiny_config(run, patience=2, **cfg))
    counters = _counters(run / "last.pt")
    assert (counters["epoch"], counters["frames"]) == (4, 256)
    assert (counters["best_success"], counters["evals_since_best"]) == (0.5, 2)
    assert _counters(run / "best.pt")["epoch"] == 2
    assert (
        "stopping at epoch 4 (256 decisions): validation SR has not improved on its best 0.500 "
        "in 2 evaluations (patience=2)" in capsys.readouterr().out
    )
    # patience=3 continues the count (2 -> 3 at 0.45): one epoch more, not three
    train(tiny_config(run, patience=3, resume=str(run / "last.pt"), **cfg))
    assert _counters(run / "last.pt")["epoch"] == 5 and queue == [0.3, 0.2, 0.1]
    # run out of patience: nothing to train, no validation
    train(tiny_config(run, patience=3, resume=str(run / "last.pt"), **cfg))
    assert _counters(run / "last.pt")["epoch"] == 5 and queue == [0.3, 0.2, 0.1]


def test_patience_zero_never_stops_and_negative_is_refused(tmp_path, monkeypatch):
    _validation(monkeypatch, [0.5, 0.4, 0.3, 0.2])
    train(tiny_config(tmp_path / "r", total_frames=256, eval_every=1))
    assert _counters(tmp_path / "r" / "last.pt")["evals_since_best"] == 3
    with pytest.raises(ValueError, match="patience must be a non-negative integer, got -1"):
        tiny_config(tmp_path, patience=-1)


# ------------------------------------------------------------------------------ aggregation
def _row(method, scenario, sr, rt=10.0, decisions=20.0, planning=0.01, episodes=4):
    if sr == 0:  # no success: no reach time, length or decisions
        rt = decisions = math.nan
    return {
        "method": method,
        "scenario": scenario,
        "episodes": episodes,
        "success_rate": sr,
        "reach_time": rt,
        "trajectory_length": 2 * rt,
        "decisions": decisions,
        "planning_time": planning,
        "collision_rate": 1 - sr,
        "timeout_rate": 0.0,
    }


def test_mean_over_seeds_against_a_hand_computation():
    seeds = [
        [_row("m", "sparse", 0.9, rt=10.0), _row("m", "dense", 0.0, rt=math.nan)],
        [_row("m", "sparse", 0.6, rt=20.0), _row("m", "dense", 0.5, rt=30.0)],
        [_row("m", "sparse", 0.75, rt=15.0), _row("m", "dense", 0.25, rt=math.nan)],
    ]
    sparse, dense = mean_over_seeds(seeds)
    assert sparse["seeds"] == 3 and sparse["scenario"] == "sparse"
    assert sparse["success_rate"] == pytest.approx(0.75)
    assert (sparse["success_rate_min"], sparse["success_rate_max"]) == (0.6, 0.9)
    assert sparse["reach_time"] == pytest.approx(15.0)
    assert dense["success_rate"] == pytest.approx(0.25)
    assert dense["reach_time"] == 30.0  # the seeds without a success have no reach time
    assert "reach_time_min" not in dense
    md = markdown_table([sparse, dense])
    assert "| Success rate (SR) | m | 0.750 (0.600-0.900) | 0.250 (0.000-0.500) | 0.500 |" in md
    with pytest.raises(ValueError, match="seed 1 has the scenarios"):
        mean_over_seeds([seeds[0], seeds[1][:1]])


def test_seed_mean_curve_cuts_to_the_shortest_run(tmp_path):
    for name, val, wall in (
        ("a", [[10, 0.2], [20, 0.4]], [[10, 100], [20, 200]]),
        ("b", [[10, 0.4], [20, 0.8], [30, 0.9]], [[10, 300], [20, 400], [30, 500]]),
    ):
        logs = tmp_path / name / "logs" / "train" / "scalars"
        logs.mkdir(parents=True)
        np.savetxt(logs / "val_success_rate.csv", val, delimiter=",")
        np.savetxt(logs / "wall_time.csv", wall, delimiter=",")
    curve = seed_mean_curve([tmp_path / "a", tmp_path / "b"])
    np.testing.assert_allclose(curve["mean"], [0.3, 0.6])
    np.testing.assert_allclose(curve["min"], [0.2, 0.4])
    np.testing.assert_allclose(curve["max"], [0.4, 0.8])
    np.testing.assert_allclose(curve["frames"], [10, 20])
    np.testing.assert_allclose(curve["wall_time"], [200, 300])


def test_training_log_merges_the_scalars_by_decision_count(tmp_path):
    """One row per logged step with every scalar logged there; validation only where it ran."""
    logs = tmp_path / "logs" / "train" / "scalars"
    logs.mkdir(parents=True)
    np.savetxt(logs / "success_rate.csv", [[64, 0.25], [128, 0.5], [192, 0.75]], delimiter=",")
    np.savetxt(logs / "val_success_rate.csv", [[128, 0.9]], delimiter=",")
    assert training_log(tmp_path) == [
        {"frames": 64, "success_rate": 0.25},
        {"frames": 128, "success_rate": 0.5, "val_success_rate": 0.9},
        {"frames": 192, "success_rate": 0.75},
    ]
    assert training_log(tmp_path / "no_run") == []


def test_training_curves_of_a_folder_without_logs_are_an_error(tmp_path):
    """A mistyped run folder is named in an error, not drawn as an empty figure."""
    logs = tmp_path / "run" / "logs" / "train" / "scalars"
    logs.mkdir(parents=True)
    np.savetxt(logs / "success_rate.csv", [[64, 0.25], [128, 0.5]], delimiter=",")
    out = plot_training_curves({"good": tmp_path / "run"}, tmp_path / "curves.png")
    assert out.is_file()
    with pytest.raises(FileNotFoundError, match="no_run .label .typo"):
        plot_training_curves(
            {"good": tmp_path / "run", "typo": tmp_path / "no_run"}, tmp_path / "bad.png"
        )
    assert not (tmp_path / "bad.png").exists()


# ------------------------------------------------------------------------------ the script
def _rows(method: str, srs, **kw) -> list[dict]:
    """Rows of ``srs``: five are the paper's scenarios, six these and spiral_narrow."""
    scenarios = EVALUATED if len(srs) == len(EVALUATED) else SCENARIOS
    return [_row(method, s, sr, **kw) for s, sr in zip(scenarios, srs, strict=True)]


def _job(runs: Path, folder: str, rows: list[dict], frames: int = 128, **config) -> Path:
    """A shipped-style job folder: config.json, eval.csv, counters.json and a validation log;
    trained to ``frames`` of its 128 decisions."""
    path = runs / folder
    logs = path / "logs" / "train" / "scalars"
    logs.mkdir(parents=True)
    cfg = PPOConfig(num_envs=8, frames_per_batch=64, total_frames=128, **config)
    (path / "config.json").write_text(json.dumps(cfg.to_dict()))
    write_csv(rows, path / "eval.csv")
    last = {"epoch": 2, "frames": frames, "wall_time": 7200.0, "best_success": 0.5}
    best = {**last, "epoch": 1, "frames": 64}
    (path / "counters.json").write_text(json.dumps({"last": last, "best": best}))
    np.savetxt(logs / "val_success_rate.csv", [[64, 0.25], [128, 0.5]], delimiter=",")
    np.savetxt(logs / "wall_time.csv", [[64, 3600], [128, 7200]], delimiter=",")
    return path


def test_reproduce_tables_from_cached_runs(tmp_path, script, monkeypatch):
    runs, out = tmp_path / "runs", tmp_path / "out"
    # sparse, dense, spiral, zigzag, hybrid and spiral_narrow
    _job(runs, "seed=0", _rows("afst", [0.9, 0.8, 0.7, 0.6, 0.5, 0.1]), seed=0)
    _job(runs, "seed=1", _rows("afst", [0.7, 0.6, 0.5, 0.4, 0.3, 0.3]), seed=1)
    _job(
        runs,
        "method=camdrl,seed=1",
        _rows("camdrl", [0.8, 0.7, 0, 0, 0.2, 0.5]),  # C2 would fail on spiral_narrow
        seed=1,
        method="camdrl",
    )
    _job(  # still training: listed, but not in the means
        runs,
        "method=camdrl,seed=0",
        _rows("camdrl", [0, 0, 0, 0.9, 0, 0]),
        frames=64,
        seed=0,
        method="camdrl",
    )
    _job(runs, "other,run", _rows("afst", [1] * 6))
    out.mkdir()
    write_csv(_rows("dwa", [0.6, 0.6, 0, 0, 0, 0.3]), out / "dwa.eval.csv")
    monkeypatch.setitem(script, "evaluate", lambda *a: pytest.fail("evaluated: not cached"))
    monkeypatch.setitem(script, "SHIPPED", {})  # not the repository's checkpoints
    argv = ["--runs", str(runs), "--out", str(out), "--episodes", "4", "--threads", "1"]
    assert script["main"](argv) == 0

    table2 = {(r["method"], r["scenario"]): r for r in read_csv(out / "table2.csv")}
    afst = table2[("AFST", "sparse")]
    assert (afst["seeds"], afst["success_rate_min"], afst["success_rate_max"]) == (2, 0.7, 0.9)
    assert afst["success_rate"] == pytest.approx(0.8)
    assert table2[("AFST", "hybrid")]["success_rate"] == pytest.approx(0.4)
    assert table2[("CAMDRL", "dense")]["seeds"] == 1
    assert {m for m, _ in table2} == {"DWA", "CAMDRL", "AFST"}
    md = (out / "table2.md").read_text()
    assert f"Made by `.venv/bin/python experiments/reproduce.py {' '.join(argv)}`" in md
    assert "**Missing runs (not in the table):** GO-DWA seed 0, SDDQN seed 0" in md
    assert "**Unfinished runs (not in the table):** CAMDRL seed 0." in md
    assert "CAMDRL, seed 0 (`method=camdrl,seed=0`): unfinished, 64 of 128 decisions" in md
    assert table2[("CAMDRL", "zigzag")]["success_rate"] == 0
    assert table2[("AFST", NARROW)]["success_rate"] == pytest.approx(0.2)
    assert [s for m, s in table2 if m == "AFST"] == list(EVALUATED)  # spiral_narrow last
    head = "| Metric | Method | Sparse | Dense | Spiral | Zigzag | Hybrid | "
    assert md.count(head + "Spiral_narrow (not the paper's) | Average |") == 2  # ours, paper's
    # the average is over the paper's five, (0.8 + 0.7 + 0.6 + 0.5 + 0.4) / 5, not spiral_narrow
    assert (
        "|  | AFST | 0.800 (0.700-0.900) | 0.700 (0.600-0.800) | 0.600 (0.500-0.700) "
        "| 0.500 (0.400-0.600) | 0.400 (0.300-0.500) | 0.200 (0.100-0.300) | 0.600 |"
    ) in md
    assert "|  | AFST | 0.946 | 0.910 | 1.000 | 0.904 | 0.778 | / | 0.908 |" in md  # the paper's
    assert md.count(reproduction.FOOTNOTE) == 1 and reproduction.PAPER_FOOTNOTE in md
    assert "not evaluated on every scenario" not in md
    assert "AFST, seed 2 (`seed=2`): missing (not trained; `afst-train -m" in md
    sweep = {r["method"]: r for r in read_csv(out / "tau_sweep.csv") if r["scenario"] == "sparse"}
    assert list(sweep) == ["τ_TP=0.4 s"] and sweep["τ_TP=0.4 s"]["success_rate"] == 0.9
    claims = (out / "claims.md").read_text()
    assert (
        "| C1 | AFST has the highest SR in every scenario (Table II) | **not checked** |" in claims
    )
    assert f"| C2 | DWA and CAMDRL ≈ 0 on {SPIRAL} and zigzag | **holds** |" in claims
    assert "| C6 |" in claims and f"**fails** | AFST dense 0.700, {SPIRAL} 0.600" in claims
    assert "(ignored): `other,run`" in claims
    assert (out / "curves.png").stat().st_size > 10_000

    _job(runs, "seed=2", _rows("afst", [0.9] * 5), seed=0)  # the wrong seed in a job's folder
    with pytest.raises(ValueError, match=r"seed=2/config.json has seed=0, but this job needs 2"):
        script["main"](argv)


def test_another_budget_reads_and_writes_its_own_evaluations(tmp_path, script, monkeypatch):
    """--max-sim-time evaluates with afst-eval's max_sim_time (and the default budget's cache
    stays untouched), caches as eval.<budget>.csv, and says so in the tables."""
    runs, out = tmp_path / "runs", tmp_path / "out"
    job = _job(runs, "seed=0", _rows("afst", [0.9] * 5), seed=0)
    training = _job(runs, "seed=1", _rows("afst", [0.9] * 5), frames=64, seed=1)
    counters = {}
    for folder in (job, training):  # best.pt present, not evaluated under this budget yet
        (folder / "best.pt").write_bytes(b"")
        (folder / "last.pt").write_bytes(b"")
        counters[folder.name] = json.loads((folder / "counters.json").read_text())
    monkeypatch.setattr(
        reproduction, "load_checkpoint", lambda p: {"counters": counters[p.parent.name][p.stem]}
    )
    seen = []

    def fake_evaluate(method, checkpoint, episodes, threads, budget, scenarios):
        seen.append((method, budget.overrides, list(scenarios)))
        return [_row(method, s, 0.5, episodes=episodes) for s in scenarios]

    monkeypatch.setitem(script, "evaluate", fake_evaluate)
    argv = ["--runs", str(runs), "--out", str(out), "--episodes", "4", "--threads", "1"]
    assert script["main"]([*argv, "--max-sim-time", "150"]) == 0
    # the run still training (seed=1) is not evaluated
    assert seen == [
        ("afst", ["max_sim_time=150.0"], list(EVALUATED)),
        ("dwa", ["max_sim_time=150.0"], list(EVALUATED)),
    ]
    assert not (training / "eval.t150.csv").exists()
    assert (job / "eval.t150.csv").is_file() and (out / "dwa.eval.t150.csv").is_file()
    table2 = {(r["method"], r["scenario"]): r for r in read_csv(out / "table2.csv")}
    assert table2[("AFST", "sparse")]["success_rate"] == 0.5  # not eval.csv's 0.9
    md = (out / "table2.md").read_text()
    assert "an episode times out after 200 decisions or 150 s of simulated time" in md
    assert "**Unfinished runs (not in the table):** AFST seed 1." in md
    assert "AFST seed 1" not in md.split("**Missing runs (not in the table):**")[1].split("\n")[0]
    assert "64 of 128 decisions; best.pt at 64 decisions (validation SR 0.50); not evaluated" in md
    assert script["main"]([*argv, "--max-sim-time", "150"]) == 0
    assert len(seen) == 2  # cached
    for bad in (["--max-decisions", "0"], ["--max-sim-time", "0"], ["--max-sim-time", "nan"]):
        with pytest.raises(SystemExit):
            script["main"]([*argv, *bad])
    assert Budget(None, 150.0000001).tag == ".t150.0000001"  # not 150's cache
    assert Budget(2000, 150.0).tag == ".d2000-t150" and Budget().tag == ""


def test_a_jobs_evaluation_is_cached_until_best_pt_changes(tmp_path):
    calls = []

    def evaluate(scenarios, episodes: int = 4) -> list[dict]:
        calls.append(episodes)
        return [_row("afst", s, 0.5, episodes=episodes) for s in scenarios]

    ckpt, cache = tmp_path / "best.pt", tmp_path / "eval.csv"
    assert cached_rows(cache, ckpt, 4, evaluate) is None  # no checkpoint, no cache
    ckpt.write_bytes(b"weights")
    os.utime(ckpt, (1000, 1000))
    assert cached_rows(cache, ckpt, 4) is None  # nothing cached, and told not to evaluate
    rows = cached_rows(cache, ckpt, 4, evaluate)
    assert len(calls) == 1 and cache.is_file() and rows[0]["success_rate"] == 0.5
    assert cached_rows(cache, ckpt, 4) == rows  # read from eval.csv, no evaluate needed
    cached_rows(cache, ckpt, 4, evaluate)
    assert len(calls) == 1  # read from eval.csv
    cached_rows(cache, ckpt, 8, lambda s: evaluate(s, 8))
    assert len(calls) == 2  # another episode count
    os.utime(ckpt, (cache.stat().st_mtime + 10,) * 2)
    assert cached_rows(cache, ckpt, 8) is None  # best.pt is newer: its cache is stale
    cached_rows(cache, ckpt, 8, lambda s: evaluate(s, 8))
    assert len(calls) == 3  # best.pt is newer than its evaluation
    assert [r["scenario"] for r in read_csv(cache)] == list(EVALUATED)  # the stale rows dropped


def test_a_cache_missing_a_scenario_evaluates_only_that_one(tmp_path):
    """Per scenario: the scenarios a cache lacks (here spiral) or holds with another episode
    count (dense) are evaluated, and only those; their rows are appended after the rows kept,
    which stay byte for byte, and the next call evaluates nothing."""
    ckpt, cache = tmp_path / "best.pt", tmp_path / "eval.csv"
    ckpt.write_bytes(b"weights")
    os.utime(ckpt, (1000, 1000))
    kept = [_row("afst", s, 0.5) for s in ("sparse", "zigzag", "hybrid", NARROW)]
    write_csv([*kept[:1], _row("afst", "dense", 0.9, episodes=8), *kept[1:]], cache)
    before = cache.read_bytes().split(b"\r\n")
    asked = []

    def evaluate(scenarios):
        asked.append(list(scenarios))
        return [_row("afst", s, 0.25) for s in scenarios]

    rows = cached_rows(cache, ckpt, 4, evaluate)
    assert asked == [["dense", SPIRAL]]  # in EVALUATED's order
    assert [r["scenario"] for r in rows] == list(EVALUATED)
    assert [r["success_rate"] for r in rows] == [0.5, 0.25, 0.25, 0.5, 0.5, 0.5]
    lines = cache.read_bytes().split(b"\r\n")
    assert lines[:2] == before[:2] and lines[2:5] == before[3:6]  # the stale dense row dropped
    assert [line.split(b",")[1] for line in lines[5:7]] == [b"dense", b"spiral"]
    assert lines[7:] == [b""]  # one line end after the last row
    assert cached_rows(cache, ckpt, 4, evaluate) == rows and len(asked) == 1
    assert {r["scenario"]: r for r in read_csv(cache)} == {r["scenario"]: r for r in rows}

    cache.write_bytes(b"\r\n".join(before))
    with pytest.raises(ValueError, match=r"asked to evaluate \['dense', 'spiral'\]"):
        cached_rows(cache, ckpt, 4, lambda scenarios: [_row("afst", "sparse", 1.0)])
    assert cache.read_bytes() == b"\r\n".join(before)  # a wrong evaluation is not cached
    assert [r["scenario"] for r in cached_rows(cache, ckpt, 4)] == [
        "sparse",
        "zigzag",
        "hybrid",
        NARROW,
    ]


def test_the_relabelled_cache_evaluates_only_the_new_spiral_with_the_same_other_numbers(
    tmp_path, script, monkeypatch, capsys
):
    """Issue 23's relabel, end to end on hand-made shipped runs (no best.pt): caches written
    before the spiral was rebuilt hold the narrow one as "spiral". --relabel-narrow renames
    those rows spiral_narrow (that field only, the mtime kept; a second call changes nothing);
    the next run evaluates only the rebuilt spiral, for the run whose shipped checkpoint is its
    best.pt (seed 0) and for DWA, and appends it. The other scenarios aggregate to the same
    numbers as before the relabel, by hand."""
    runs, out = tmp_path / "runs", tmp_path / "out"
    old = {0: [0.9, 0.8, 0.1, 0.6, 0.5], 1: [0.7, 0.6, 0.3, 0.4, 0.3]}  # spiral: the narrow one
    jobs = {
        seed: _job(runs, f"seed={seed}", _rows("afst", srs), seed=seed) for seed, srs in old.items()
    }
    out.mkdir()
    write_csv(_rows("dwa", [0.6, 0.6, 0.05, 0.0, 0.0]), out / "dwa.eval.csv")
    caches = [jobs[0] / "eval.csv", jobs[1] / "eval.csv", out / "dwa.eval.csv"]
    for cache in caches:
        os.utime(cache, (2000, 2000))
    before = {cache: cache.read_bytes() for cache in caches}
    sweep = {j.folder: j for j in script["sweep_jobs"]()}
    afst = [sweep["seed=0"], sweep["seed=1"]]

    def table() -> dict:
        results = {"AFST": [reproduction.load_job(j, runs, 4) for j in afst]}
        return {r["scenario"]: r for r in aggregate(["AFST"], results)}

    unlabelled = table()
    argv = ["--runs", str(runs), "--out", str(out), "--episodes", "4", "--threads", "1"]
    assert script["main"]([*argv, "--relabel-narrow"]) == 0
    assert "eval.csv: 1 spiral row(s) renamed spiral_narrow" in capsys.readouterr().out
    for cache in caches:
        assert cache.read_bytes() == before[cache].replace(b",spiral,", b",spiral_narrow,")
        assert cache.stat().st_mtime == 2000
    assert all(relabel_narrow(cache) == 0 for cache in caches)  # once only
    relabelled = table()
    for scenario in ("sparse", "dense", "zigzag", "hybrid"):
        assert relabelled[scenario] == unlabelled[scenario]
    assert relabelled[NARROW] == {**unlabelled[SPIRAL], "scenario": NARROW}
    assert SPIRAL not in relabelled  # nothing evaluated on the rebuilt one yet

    # seed 0's best.pt is shipped; seed 1's "shipped" copy is another checkpoint
    shipped = {0: tmp_path / "afst.pt", 1: tmp_path / "afst-1.pt"}
    for path in shipped.values():
        path.write_bytes(b"")
    counters = {
        shipped[0]: json.loads((jobs[0] / "counters.json").read_text())["best"],
        shipped[1]: {"epoch": 99, "frames": 6400},
    }
    monkeypatch.setitem(script, "SHIPPED", {f"seed={k}": str(v) for k, v in shipped.items()})
    monkeypatch.setattr(reproduction, "load_checkpoint", lambda p: {"counters": counters[p]})
    seen = []

    def fake_evaluate(method, checkpoint, episodes, threads, budget, scenarios):
        seen.append((method, checkpoint, list(scenarios)))
        return [_row(method, s, 0.4 if method == "afst" else 0.0) for s in scenarios]

    monkeypatch.setitem(script, "evaluate", fake_evaluate)
    assert script["main"](argv) == 0
    assert seen == [("afst", shipped[0], [SPIRAL]), ("dwa", None, [SPIRAL])]
    for cache in (jobs[0] / "eval.csv", out / "dwa.eval.csv"):
        text = cache.read_bytes()
        assert text.startswith(before[cache].replace(b",spiral,", b",spiral_narrow,"))
        assert text.count(b"\r\n") == 7 and b",spiral,4," in text.split(b"\r\n")[-2]
    assert read_csv(jobs[1] / "eval.csv") == read_csv(caches[1])  # not evaluated

    # by hand: sparse (0.9 + 0.7) / 2 = 0.8, dense 0.7, zigzag 0.5, hybrid 0.4 as before; the
    # rebuilt spiral seed 0's 0.4 alone; spiral_narrow (0.1 + 0.3) / 2 = 0.2; the average over
    # the paper's five (0.8 + 0.7 + 0.4 + 0.5 + 0.4) / 5 = 0.56
    table2 = {r["scenario"]: r for r in read_csv(out / "table2.csv") if r["method"] == "AFST"}
    assert list(table2) == list(EVALUATED)
    for scenario, (sr, seeds) in {
        "sparse": (0.8, 2),
        "dense": (0.7, 2),
        SPIRAL: (0.4, 1),
        "zigzag": (0.5, 2),
        "hybrid": (0.4, 2),
        NARROW: (0.2, 2),
    }.items():
        assert table2[scenario]["success_rate"] == pytest.approx(sr)
        assert table2[scenario]["seeds"] == seeds
        if scenario not in (SPIRAL, NARROW):
            assert table2[scenario]["success_rate"] == pytest.approx(
                relabelled[scenario]["success_rate"]
            )
    md = (out / "table2.md").read_text()
    assert "| 0.400 (0.300-0.500) | 0.200 (0.100-0.300) | 0.560 |" in md
    assert (
        "(each left out of those cells, whose mean is over fewer seeds):** AFST seed 1 (spiral)."
        in md
    )
    assert "AFST, seed 0 (`seed=0`): finished" in md and f"best.pt shipped as {shipped[0]}" in md
    assert f"{shipped[1]} is not its best.pt (other counters), not used" in md
    assert "average test SR 0.640; not evaluated" not in md  # seed 0 now has all six
    assert "average test SR 0.640" in md  # (0.9 + 0.8 + 0.4 + 0.6 + 0.5) / 5
    assert "(`seed=1`): finished" in md and "not evaluated on spiral\n" in md
    claims = (out / "claims.md").read_text()
    assert "AFST dense 0.700, spiral 0.400, zigzag 0.500, hybrid 0.400 (≥ 0.75)" in claims
    assert script["main"](argv) == 0 and len(seen) == 2  # cached now


def test_evaluate_a_checkpoint_in_a_folder_named_by_hydra(tmp_path, script):
    run = tmp_path / "ablation=elu,seed=0"
    train(tiny_config(run, total_frames=64))
    rows = script["evaluate"]("afst", run / "last.pt", 1, 1)
    assert [r["scenario"] for r in rows] == list(EVALUATED)
    assert all(r["episodes"] == 1 and set(COLUMNS) <= set(r) for r in rows)


# ------------------------------------------------------------------------------ claims
def _tables(t2: dict, t3: dict, sweep: dict, **kw) -> dict:
    def table(srs: dict) -> dict:
        return table_of([r for m, v in srs.items() for r in _rows(m, v, **kw.get(m, {}))])

    return {"t2": table(t2), "t3": table(t3), "sweep": table(sweep)}


GOOD_T2 = {
    "DWA": [0.6, 0.6, 0, 0, 0],
    "CAMDRL": [0.8, 0.7, 0, 0.04, 0.5],
    "GO-DWA": [0.85, 0.7, 0.6, 0.1, 0.2],
    "SDDQN": [0.85, 0.85, 0.8, 0.1, 0.6],
    "AFST": [0.95, 0.9, 0.95, 0.9, 0.85],
}
GOOD_T3 = {
    "-ELU": [0.9, 0.8, 0.9, 0.5, 0.5],
    "-2D-to-3D": [0.9, 0.8, 0.1, 0, 0.5],
    "-EGAE": [0.7, 0.6, 0.2, 0, 0.4],
    "-SMDP": [0.95, 0.9, 0.95, 0.8, 0.7],
    "AFST": GOOD_T2["AFST"],
}
GOOD_SWEEP = {
    "τ_TP=0.1 s": [0.8, 0.7, 0.5, 0.5, 0.5],
    "τ_TP=0.2 s": [0.95, 0.9, 0.9, 0.85, 0.8],
    "τ_TP=0.4 s": GOOD_T2["AFST"],
    "τ_TP=0.8 s": [0.9, 0.9, 0.95, 0.85, 0.8],
}
FAST = {"AFST": {"decisions": 20.0, "planning": 0.005}, "CAMDRL": {"decisions": 45.0}}


def _verdicts(tables) -> dict:
    return {c["id"]: c["verdict"] for c in check_claims(tables)}


def test_claims_hold_on_a_table_where_they_hold():
    claims = check_claims(_tables(GOOD_T2, GOOD_T3, GOOD_SWEEP, **FAST))
    assert {c["id"]: c["verdict"] for c in claims} == dict.fromkeys(
        ("C1", "C2", "C3", "C4", "C5", "C6", "T1"), "holds"
    )
    c1, *_, c5, c6, t1 = claims
    assert "sparse 0.950 vs 0.850 (GO-DWA)" in c1["ours"] and "zigzag 0.900 vs 0.100" in c1["ours"]
    assert "decisions AFST/CAMDRL: sparse 20.0/45.0" in c5["ours"] and "zigzag" in c5["ours"]
    assert SPIRAL not in c5["ours"]  # CAMDRL never succeeds there: no decisions to compare
    assert "hybrid 0.850" in c6["ours"] and "AFST average SR 0.910" in t1["ours"]
    # the paper's column: the same tests on its Tables II-IV
    assert {c["id"]: c["paper_verdict"] for c in claims} == {
        **dict.fromkeys(("C1", "C2", "C3", "C5", "C6", "T1"), "holds"),
        "C4": "not checked",
    }
    assert "-ELU 0.771" in claims[2]["paper"]


def test_claims_fail_on_a_table_where_they_fail():
    t2 = {**GOOD_T2, "SDDQN": [0.85, 0.85, 0.8, 0.95, 0.6], "CAMDRL": [0.8, 0.7, 0.1, 0, 0.5]}
    t2["AFST"] = [0.95, 0.9, 0.95, 0.9, 0.7]
    t3 = {**GOOD_T3, "-SMDP": [0.97, 0.95, 0.95, 0.9, 0.8], "AFST": t2["AFST"]}
    sweep = {**GOOD_SWEEP, "τ_TP=0.8 s": [0.8, 0.7, 0.7, 0.6, 0.6], "τ_TP=0.4 s": t2["AFST"]}
    slow = {"AFST": {"decisions": 50.0, "planning": 0.005}, "CAMDRL": {"decisions": 45.0}}
    assert _verdicts(_tables(t2, t3, sweep, **slow)) == dict.fromkeys(
        ("C1", "C2", "C3", "C4", "C5", "C6", "T1"), "fails"
    )
    # one step at a time: each table change fails its own claim only
    flat_but_not_worse = {**GOOD_SWEEP, "τ_TP=0.1 s": GOOD_T2["AFST"]}
    verdicts = _verdicts(_tables(GOOD_T2, GOOD_T3, flat_but_not_worse, **FAST))
    assert verdicts["C4"] == "fails" and verdicts["C1"] == verdicts["C3"] == "holds"


def test_claims_with_missing_runs_are_not_checked():
    t2 = {k: v for k, v in GOOD_T2.items() if k != "GO-DWA"}
    tables = _tables(t2, {"AFST": GOOD_T2["AFST"]}, {}, **FAST)
    verdicts = _verdicts(tables)
    assert verdicts["C1"] == verdicts["C3"] == verdicts["C4"] == "not checked"
    assert verdicts["C2"] == verdicts["C5"] == verdicts["C6"] == "holds"
    c1 = check_claims(tables)[0]
    assert c1["ours"].startswith("missing: GO-DWA; so far AFST vs the best other: sparse 0.950")


def test_a_claim_about_every_run_fails_on_the_present_runs_alone():
    """C1 and C3 are about every method or ablation: one counterexample among the present runs
    is a fail that no missing run can undo; a hold waits for the missing runs."""
    t2 = {k: v for k, v in GOOD_T2.items() if k != "GO-DWA"}
    t2["DWA"] = [0.5, 0.99, 0, 0, 0]  # above AFST on dense
    t3 = {k: v for k, v in GOOD_T3.items() if k not in ("-EGAE", "-ELU")}
    t3["-SMDP"] = [0.99] * 5  # above AFST on average
    claims = check_claims(_tables(t2, t3, {}, **FAST))
    c1, _, c3 = claims[:3]
    assert c1["verdict"] == c3["verdict"] == "fails"
    assert "dense 0.900 vs 0.990 (DWA)" in c1["ours"]
    assert c1["ours"].endswith("(GO-DWA missing, which cannot undo the fail)")
    assert "-SMDP 0.990" in c3["ours"] and "-ELU" not in c3["ours"].split("(")[0]
    assert c3["ours"].endswith("(-ELU, -EGAE missing, which cannot undo the fail)")


# ------------------------------------------------------------------------------ tables by hand
def _result(folder: str, label: str, seed: int, rows: list[dict] | None, **kw) -> Result:
    return Result(Job(folder, (label,), seed, "train it", ()), rows, f"{folder} state", **kw)


def test_a_table_and_its_claims_against_a_hand_computation(tmp_path):
    """Table II of made-up results, worked out by hand: each cell is the mean over the evaluated,
    finished seeds of its label (a run still training and a missing run are listed, not
    averaged), SR with its min-max over seeds; and two claims on that table."""

    def afst(seed: int, srs: list[float], rt: float) -> list[dict]:
        return [_row("afst", s, sr, rt=rt) for s, sr in zip(SCENARIOS, srs, strict=True)]

    results = {
        "AFST": [
            _result("seed=0", "AFST", 0, afst(0, [1.0, 0.8, 0.0, 0.5, 0.6], rt=10.0)),
            _result("seed=1", "AFST", 1, afst(1, [0.8, 0.6, 0.2, 0.3, 0.4], rt=20.0)),
            _result("seed=2", "AFST", 2, afst(2, [0.0] * 5, rt=5.0), unfinished=True),
            _result("seed=3", "AFST", 3, None),
        ],
        "CAMDRL": [_result("c0", "CAMDRL", 0, _rows("camdrl", [0.7, 0.5, 0.0, 0.0, 0.55]))],
    }
    # by hand, AFST over seeds 0 and 1: SR (mean, min, max) and reach time per scenario; seed 0
    # has no success in the spiral, so seed 1 alone gives its reach time there
    hand = {
        "sparse": (0.9, 0.8, 1.0, 15.0),
        "dense": (0.7, 0.6, 0.8, 15.0),
        SPIRAL: (0.1, 0.0, 0.2, 20.0),
        "zigzag": (0.4, 0.3, 0.5, 15.0),
        "hybrid": (0.5, 0.4, 0.6, 15.0),
    }
    rows = write_table("t2", "Table II", TABLE2, results, tmp_path, "CMD", "## Paper\n")
    assert [(r["method"], r["scenario"]) for r in rows] == [
        (m, s)
        for m in ("CAMDRL", "AFST")
        for s in SCENARIOS  # Table II's order, the labels
    ]
    for r in rows[5:]:
        sr, low, high, rt = hand[r["scenario"]]
        assert r["seeds"] == 2
        assert r["success_rate"] == pytest.approx(sr)
        assert (r["success_rate_min"], r["success_rate_max"]) == (low, high)
        assert r["reach_time"] == pytest.approx(rt)
        assert r["collision_rate"] == pytest.approx(1 - sr)
    assert [r["seeds"] for r in rows[:5]] == [1] * 5
    csv_rows = read_csv(tmp_path / "t2.csv")
    assert list(csv_rows[0]) == list(reproduction.TABLE_COLUMNS)
    assert [r["success_rate"] for r in csv_rows] == pytest.approx([r["success_rate"] for r in rows])

    md = (tmp_path / "t2.md").read_text()
    assert md.startswith("# Table II\n\nMade by `CMD`. Test episodes: seed 100000, Mode1")
    assert "an episode times out after 200 decisions.\n" in md
    # SR average (0.9 + 0.7 + 0.1 + 0.4 + 0.5) / 5 = 0.52; CAMDRL's 1.75 / 5 = 0.35, one seed
    assert "| Success rate (SR) | CAMDRL | 0.700 | 0.500 | 0.000 | 0.000 | 0.550 | 0.350 |" in md
    assert (
        "|  | AFST | 0.900 (0.800-1.000) | 0.700 (0.600-0.800) | 0.100 (0.000-0.200) "
        "| 0.400 (0.300-0.500) | 0.500 (0.400-0.600) | 0.520 |"
    ) in md
    # reach time: CAMDRL has none in spiral and zigzag (no average); AFST's (4 x 15 + 20) / 5
    assert "| Reach time (RT) [s] | CAMDRL | 10.0 | 10.0 | / | / | 10.0 | / |" in md
    assert "|  | AFST | 15.0 | 15.0 | 20.0 | 15.0 | 15.0 | 16.0 |" in md
    assert "**Missing runs (not in the table):** AFST seed 3.\n" in md
    assert "**Unfinished runs (not in the table):** AFST seed 2.\n" in md
    assert "\n## Paper\n\n## Runs\n\n- CAMDRL, seed 0 (`c0`): c0 state\n" in md
    assert md.endswith("- AFST, seed 3 (`seed=3`): seed=3 state\n")

    t2 = table_of(rows)
    # C1 by hand: AFST's means beat CAMDRL's but in hybrid (0.500 < 0.550); the fail stands
    # whatever the three missing methods would give
    verdict, text = claim_c1(t2)
    assert verdict is False
    assert f"{SPIRAL} 0.100 vs 0.000 (CAMDRL); zigzag 0.400 vs 0.000 (CAMDRL)" in text
    assert "hybrid 0.500 vs 0.550 (CAMDRL)" in text
    assert text.endswith("(DWA, GO-DWA, SDDQN missing, which cannot undo the fail)")
    assert target_average(t2) == (False, "AFST average SR 0.520 (≥ 0.9)")
