"""Issue 10's job: resume=auto, a resumable ``afst-train -m +experiment=reproduce`` sweep (one
folder per job), early stopping on validation SR (patience), and experiments/reproduce.py's
mean over seeds, evaluation cache and claims, on tiny budgets and hand-made tables."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import sys
from pathlib import Path

import hydra
import numpy as np
import pytest
from tiny_runs import TINY_ARGS, tiny_config

from afst_rl.checkpoint import load_checkpoint
from afst_rl.episodes import EvalSummary
from afst_rl.evaluation.curves import seed_mean_curve, training_log
from afst_rl.evaluation.tables import COLUMNS, markdown_table, mean_over_seeds, write_csv
from afst_rl.training import loop
from afst_rl.training.cli import CONF_DIR, config_from_hydra
from afst_rl.training.dqn import DQNConfig
from afst_rl.training.ppo import PPOConfig
from afst_rl.training.train import train

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "reproduce.py"
PPO_ONLY = set(PPOConfig.__dataclass_fields__) - set(DQNConfig.__dataclass_fields__)
SDDQN_ARGS = [a for a in TINY_ARGS if a.split("=")[0] not in PPO_ONLY] + ["replay_size=1024"]


@pytest.fixture(scope="module")
def reproduce():
    spec = importlib.util.spec_from_file_location("reproduce", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["reproduce"] = module  # its dataclasses look the module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules["reproduce"]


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
        with pytest.raises(KeyboardInterrupt):
            cli(*sweep)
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


# ------------------------------------------------------------------------------ the script
def _rows(method: str, srs, **kw) -> list[dict]:
    scenarios = ("sparse", "dense", "spiral", "zigzag", "hybrid")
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


def test_reproduce_tables_from_cached_runs(tmp_path, reproduce, monkeypatch):
    runs, out = tmp_path / "runs", tmp_path / "out"
    _job(runs, "seed=0", _rows("afst", [0.9, 0.8, 0.7, 0.6, 0.5]), seed=0)
    _job(runs, "seed=1", _rows("afst", [0.7, 0.6, 0.5, 0.4, 0.3]), seed=1)
    _job(
        runs,
        "method=camdrl,seed=1",
        _rows("camdrl", [0.8, 0.7, 0, 0, 0.2]),
        seed=1,
        method="camdrl",
    )
    _job(  # still training: listed, but not in the means
        runs,
        "method=camdrl,seed=0",
        _rows("camdrl", [0, 0, 0, 0.9, 0]),
        frames=64,
        seed=0,
        method="camdrl",
    )
    _job(runs, "other,run", _rows("afst", [1] * 5))
    out.mkdir()
    write_csv(_rows("dwa", [0.6, 0.6, 0, 0, 0]), out / "dwa.eval.csv")
    monkeypatch.setattr(reproduce, "evaluate", lambda *a: pytest.fail("evaluated: not cached"))
    argv = ["--runs", str(runs), "--out", str(out), "--episodes", "4", "--threads", "1"]
    assert reproduce.main(argv) == 0

    table2 = {(r["method"], r["scenario"]): r for r in _read(out / "table2.csv")}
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
    assert "|  | AFST | 0.800 (0.700-0.900) | 0.700 (0.600-0.800) |" in md
    assert "|  | AFST | 0.946 | 0.910 | 1.000 | 0.904 | 0.778 | 0.908 |" in md  # the paper's
    assert "AFST, seed 2 (`seed=2`): missing (not trained; `afst-train -m" in md
    sweep = {r["method"]: r for r in _read(out / "tau_sweep.csv") if r["scenario"] == "sparse"}
    assert list(sweep) == ["τ_TP=0.4 s"] and sweep["τ_TP=0.4 s"]["success_rate"] == 0.9
    claims = (out / "claims.md").read_text()
    assert (
        "| C1 | AFST has the highest SR in every scenario (Table II) | **not checked** |" in claims
    )
    assert "| C2 | DWA and CAMDRL ≈ 0 on spiral and zigzag | **holds** |" in claims
    assert "| C6 |" in claims and "**fails** | AFST dense 0.700, spiral 0.600" in claims
    assert "(ignored): `other,run`" in claims
    assert (out / "curves.png").stat().st_size > 10_000

    _job(runs, "seed=2", _rows("afst", [0.9] * 5), seed=0)  # the wrong seed in a job's folder
    with pytest.raises(ValueError, match=r"seed=2/config.json has seed=0, but this job needs 2"):
        reproduce.main(argv)


def test_another_budget_reads_and_writes_its_own_evaluations(tmp_path, reproduce, monkeypatch):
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
        reproduce, "load_checkpoint", lambda p: {"counters": counters[p.parent.name][p.stem]}
    )
    seen = []

    def fake_evaluate(method, checkpoint, episodes, threads, budget):
        seen.append((method, budget.overrides))
        return _rows(method, [0.5] * 5, episodes=episodes)

    monkeypatch.setattr(reproduce, "evaluate", fake_evaluate)
    argv = ["--runs", str(runs), "--out", str(out), "--episodes", "4", "--threads", "1"]
    assert reproduce.main([*argv, "--max-sim-time", "150"]) == 0
    # the run still training (seed=1) is not evaluated
    assert seen == [("afst", ["max_sim_time=150.0"]), ("dwa", ["max_sim_time=150.0"])]
    assert not (training / "eval.t150.csv").exists()
    assert (job / "eval.t150.csv").is_file() and (out / "dwa.eval.t150.csv").is_file()
    table2 = {(r["method"], r["scenario"]): r for r in _read(out / "table2.csv")}
    assert table2[("AFST", "sparse")]["success_rate"] == 0.5  # not eval.csv's 0.9
    md = (out / "table2.md").read_text()
    assert "an episode times out after 200 decisions or 150 s of simulated time" in md
    assert "**Unfinished runs (not in the table):** AFST seed 1." in md
    assert "AFST seed 1" not in md.split("**Missing runs (not in the table):**")[1].split("\n")[0]
    assert "64 of 128 decisions; best.pt at 64 decisions (validation SR 0.50); not evaluated" in md
    assert reproduce.main([*argv, "--max-sim-time", "150"]) == 0
    assert len(seen) == 2  # cached
    for bad in (["--max-decisions", "0"], ["--max-sim-time", "0"], ["--max-sim-time", "nan"]):
        with pytest.raises(SystemExit):
            reproduce.main([*argv, *bad])
    assert reproduce.Budget(None, 150.0000001).tag == ".t150.0000001"  # not 150's cache
    assert reproduce.Budget(2000, 150.0).tag == ".d2000-t150" and reproduce.Budget().tag == ""


def _read(path: Path) -> list[dict]:
    from afst_rl.evaluation.tables import read_csv

    return read_csv(path)


def test_a_jobs_evaluation_is_cached_until_best_pt_changes(tmp_path, reproduce, monkeypatch):
    calls = []
    monkeypatch.setattr(
        reproduce, "evaluate", lambda *a: calls.append(a) or _rows("afst", [0.5] * 5)
    )
    ckpt, cache = tmp_path / "best.pt", tmp_path / "eval.csv"
    assert reproduce.cached_rows(cache, ckpt, "afst", 4, 1) is None  # no checkpoint, no cache
    ckpt.write_bytes(b"weights")
    os.utime(ckpt, (1000, 1000))
    rows = reproduce.cached_rows(cache, ckpt, "afst", 4, 1)
    assert len(calls) == 1 and cache.is_file() and rows[0]["success_rate"] == 0.5
    reproduce.cached_rows(cache, ckpt, "afst", 4, 1)
    assert len(calls) == 1  # read from eval.csv
    reproduce.cached_rows(cache, ckpt, "afst", 8, 1)
    assert len(calls) == 2  # another episode count
    os.utime(ckpt, (cache.stat().st_mtime + 10,) * 2)
    reproduce.cached_rows(cache, ckpt, "afst", 4, 1)
    assert len(calls) == 3  # best.pt is newer than its evaluation


def test_evaluate_a_checkpoint_in_a_folder_named_by_hydra(tmp_path, reproduce):
    run = tmp_path / "ablation=elu,seed=0"
    train(tiny_config(run, total_frames=64))
    rows = reproduce.evaluate("afst", run / "last.pt", 1, 1)
    assert [r["scenario"] for r in rows] == list(reproduce.SCENARIOS)
    assert all(r["episodes"] == 1 and set(COLUMNS) <= set(r) for r in rows)


# ------------------------------------------------------------------------------ claims
def _tables(reproduce, t2: dict, t3: dict, sweep: dict, **kw) -> dict:
    def table(srs: dict) -> dict:
        return reproduce.table_of([r for m, v in srs.items() for r in _rows(m, v, **kw.get(m, {}))])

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


def _verdicts(reproduce, tables) -> dict:
    return {c["id"]: c["verdict"] for c in reproduce.check_claims(tables)}


def test_claims_hold_on_a_table_where_they_hold(reproduce):
    claims = reproduce.check_claims(_tables(reproduce, GOOD_T2, GOOD_T3, GOOD_SWEEP, **FAST))
    assert {c["id"]: c["verdict"] for c in claims} == dict.fromkeys(
        ("C1", "C2", "C3", "C4", "C5", "C6", "T1"), "holds"
    )
    c1, *_, c5, c6, t1 = claims
    assert "sparse 0.950 vs 0.850 (GO-DWA)" in c1["ours"] and "zigzag 0.900 vs 0.100" in c1["ours"]
    assert "decisions AFST/CAMDRL: sparse 20.0/45.0" in c5["ours"] and "zigzag" in c5["ours"]
    assert "spiral" not in c5["ours"]  # CAMDRL never succeeds there: no decisions to compare
    assert "hybrid 0.850" in c6["ours"] and "AFST average SR 0.910" in t1["ours"]
    # the paper's column: the same tests on its Tables II-IV
    assert {c["id"]: c["paper_verdict"] for c in claims} == {
        **dict.fromkeys(("C1", "C2", "C3", "C5", "C6", "T1"), "holds"),
        "C4": "not checked",
    }
    assert "-ELU 0.771" in claims[2]["paper"]


def test_claims_fail_on_a_table_where_they_fail(reproduce):
    t2 = {**GOOD_T2, "SDDQN": [0.85, 0.85, 0.8, 0.95, 0.6], "CAMDRL": [0.8, 0.7, 0.1, 0, 0.5]}
    t2["AFST"] = [0.95, 0.9, 0.95, 0.9, 0.7]
    t3 = {**GOOD_T3, "-SMDP": [0.97, 0.95, 0.95, 0.9, 0.8], "AFST": t2["AFST"]}
    sweep = {**GOOD_SWEEP, "τ_TP=0.8 s": [0.8, 0.7, 0.7, 0.6, 0.6], "τ_TP=0.4 s": t2["AFST"]}
    slow = {"AFST": {"decisions": 50.0, "planning": 0.005}, "CAMDRL": {"decisions": 45.0}}
    assert _verdicts(reproduce, _tables(reproduce, t2, t3, sweep, **slow)) == dict.fromkeys(
        ("C1", "C2", "C3", "C4", "C5", "C6", "T1"), "fails"
    )
    # one step at a time: each table change fails its own claim only
    flat_but_not_worse = {**GOOD_SWEEP, "τ_TP=0.1 s": GOOD_T2["AFST"]}
    verdicts = _verdicts(
        reproduce, _tables(reproduce, GOOD_T2, GOOD_T3, flat_but_not_worse, **FAST)
    )
    assert verdicts["C4"] == "fails" and verdicts["C1"] == verdicts["C3"] == "holds"


def test_claims_with_missing_runs_are_not_checked(reproduce):
    t2 = {k: v for k, v in GOOD_T2.items() if k != "GO-DWA"}
    tables = _tables(reproduce, t2, {"AFST": GOOD_T2["AFST"]}, {}, **FAST)
    verdicts = _verdicts(reproduce, tables)
    assert verdicts["C1"] == verdicts["C3"] == verdicts["C4"] == "not checked"
    assert verdicts["C2"] == verdicts["C5"] == verdicts["C6"] == "holds"
    c1 = reproduce.check_claims(tables)[0]
    assert c1["ours"].startswith("missing: GO-DWA; so far AFST vs the best other: sparse 0.950")


def test_a_claim_about_every_run_fails_on_the_present_runs_alone(reproduce):
    """C1 and C3 are about every method or ablation: one counterexample among the present runs
    is a fail that no missing run can undo; a hold waits for the missing runs."""
    t2 = {k: v for k, v in GOOD_T2.items() if k != "GO-DWA"}
    t2["DWA"] = [0.5, 0.99, 0, 0, 0]  # above AFST on dense
    t3 = {k: v for k, v in GOOD_T3.items() if k not in ("-EGAE", "-ELU")}
    t3["-SMDP"] = [0.99] * 5  # above AFST on average
    claims = reproduce.check_claims(_tables(reproduce, t2, t3, {}, **FAST))
    c1, _, c3 = claims[:3]
    assert c1["verdict"] == c3["verdict"] == "fails"
    assert "dense 0.900 vs 0.990 (DWA)" in c1["ours"]
    assert c1["ours"].endswith("(GO-DWA missing, which cannot undo the fail)")
    assert "-SMDP 0.990" in c3["ours"] and "-ELU" not in c3["ours"].split("(")[0]
    assert c3["ours"].endswith("(-ELU, -EGAE missing, which cannot undo the fail)")


# The shipped jobs behind each row of the three tables, written out here (not taken from
# experiments/reproduce.py's sweep_jobs); "dwa" is the DWA evaluation shipped beside the tables.
SEEDS = {
    "AFST": ["seed=0", "seed=1", "seed=2"],
    **{
        label: [f"ablation={a},seed=0", f"ablation={a},seed=1"]
        for a, label in (("elu", "-ELU"), ("tp", "-2D-to-3D"), ("egae", "-EGAE"), ("smdp", "-SMDP"))
    },
}
SHIPPED_TABLES = {
    "table2.csv": {
        "DWA": ["dwa"],
        "CAMDRL": ["method=camdrl,seed=0", "method=camdrl,seed=1"],
        "GO-DWA": ["method=go_dwa,patience=10"],
        "SDDQN": ["method=sddqn,seed=0", "method=sddqn,seed=1"],
        "AFST": SEEDS["AFST"],
    },
    "table3.csv": {k: SEEDS[k] for k in ("-ELU", "-2D-to-3D", "-EGAE", "-SMDP", "AFST")},
    "tau_sweep.csv": {
        "τ_TP=0.1 s": ["action.tau_tp=0.1"],
        "τ_TP=0.2 s": ["action.tau_tp=0.2"],
        "τ_TP=0.4 s": ["seed=0"],
        "τ_TP=0.8 s": ["action.tau_tp=0.8"],
    },
}
METRIC_COLUMNS = COLUMNS[2:]  # the result files' numeric columns (after method, scenario)


def _hand_mean(evaluations: list[list[dict]]) -> dict[str, dict[str, float]]:
    """{scenario: {metric: mean}} of per-seed CSV rows, by hand: the mean over the seeds that
    have a value ("nan": no success, so no reach time), nan when none has; the seed count; and
    the success rate's min and max over seeds."""
    out: dict[str, dict[str, float]] = {}
    for scenario in [r["scenario"] for r in evaluations[0]]:
        rows = [next(r for r in seed if r["scenario"] == scenario) for seed in evaluations]
        cell = {"seeds": float(len(rows))}
        for key in METRIC_COLUMNS:
            values = [float(r[key]) for r in rows if r[key] != "nan"]
            cell[key] = sum(values) / len(values) if values else math.nan
        rates = [float(r["success_rate"]) for r in rows]
        cell["success_rate_min"], cell["success_rate_max"] = min(rates), max(rates)
        out[scenario] = cell
    return out


def _csv_rows(path: Path) -> list[dict]:
    import csv

    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    "out, budget",
    [("", []), ("time_budget", ["--max-decisions", "2000", "--max-sim-time", "150"])],
)
def test_the_shipped_runs_give_tables_of_their_means_over_seeds(tmp_path, reproduce, out, budget):
    """The README's "from shipped runs" commands: results/reproduce/runs (in the repository, not
    ignored) gives tables whose every cell is the mean over the seeds of its method, computed by
    hand here from the jobs' own evaluations (eval.csv, or eval.d2000-t150.csv with the
    time-out of results/reproduce/time_budget), with the success rate's min-max over seeds."""
    runs = SCRIPT.parents[1] / "results" / "reproduce" / "runs"
    shipped = runs.parent / out
    tag = reproduce.Budget(*([2000, 150.0] if budget else [])).tag
    dwa = f"dwa.eval{tag}.csv"
    (tmp_path / dwa).write_bytes((shipped / dwa).read_bytes())
    argv = ["--runs", str(runs), "--out", str(tmp_path), "--threads", "1", *budget]
    assert reproduce.main(argv) == 0
    for table, labels in SHIPPED_TABLES.items():
        got = _csv_rows(tmp_path / table)
        scenarios = ["sparse", "dense", "spiral", "zigzag", "hybrid"]
        assert [(r["method"], r["scenario"]) for r in got] == [
            (label, s) for label in labels for s in scenarios
        ], table
        for label, jobs in labels.items():
            paths = [
                tmp_path / dwa if job == "dwa" else runs / job / f"eval{tag}.csv" for job in jobs
            ]
            expected = _hand_mean([_csv_rows(p) for p in paths])
            for r in (r for r in got if r["method"] == label):
                want = expected[r["scenario"]]
                for key, value in want.items():
                    where = f"{table} {label} {r['scenario']} {key}"
                    if math.isnan(value):
                        assert math.isnan(float(r[key])), where
                    else:
                        assert float(r[key]) == pytest.approx(value, rel=1e-12), where
