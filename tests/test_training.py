"""Learning pipeline: Hydra configs, the training CLI, checkpoints (resume, atomic saves, clear
errors), the evaluation runner's reproducibility, result tables, and one slow learning test."""

from __future__ import annotations

import copy
import csv
import json
import math
import sys
from pathlib import Path

import hydra
import pytest
import torch
from tensordict import TensorDict
from tiny_runs import tiny_config
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives.value import GAE

from afst_rl import checkpoint as ckpt_mod
from afst_rl import keys
from afst_rl.checkpoint import (
    CheckpointError,
    load_checkpoint,
    load_state,
    save_checkpoint,
)
from afst_rl.episodes import EpisodeRecord, EvalSummary, run_episodes
from afst_rl.evaluation.cli import compose_eval
from afst_rl.evaluation.cli import main as eval_main
from afst_rl.evaluation.policies import load_learned
from afst_rl.evaluation.tables import COLUMNS, markdown_table, write_csv
from afst_rl.modules import NetworkSpec
from afst_rl.modules.networks import observation_keys
from afst_rl.objectives import EGAE, SMDPTD0, make_estimator
from afst_rl.training import loop, ppo
from afst_rl.training.cli import CONF_DIR, config_from_hydra
from afst_rl.training.cli import main as train_main
from afst_rl.training.collect import make_collector
from afst_rl.training.factory import ActionConfig, make_env
from afst_rl.training.logging import make_logger
from afst_rl.training.ppo import PPOConfig as TrainConfig
from afst_rl.training.ppo import build_networks
from afst_rl.training.run import evaluate_validation
from afst_rl.training.seeding import seed_everything
from afst_rl.training.train import train
from afst_rl.transforms import Direct3D, FixedDuration, TPSpaceAction
from afst_rl.world import make_scenario

METHODS = ("afst", "camdrl")
ABLATIONS = ("none", "elu", "egae", "smdp", "tp")


def compose(*overrides: str, config: str = "train"):
    with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra.compose(config, overrides=list(overrides))


def fake_obs(n: int = 2) -> TensorDict:
    g = torch.Generator().manual_seed(0)
    return TensorDict(
        {
            keys.LOCAL_MAP: torch.rand(n, 1, 48, 48, generator=g),
            keys.GOAL: torch.randn(n, 2, generator=g) * 3,
        },
        batch_size=[n],
    )


# ------------------------------------------------------------------------------ Hydra configs
@pytest.mark.parametrize("ablation", ABLATIONS)
@pytest.mark.parametrize("method", METHODS)
def test_method_and_ablation_compose_and_instantiate(method, ablation):
    cfg = config_from_hydra(compose(f"method={method}", f"ablation={ablation}"))
    assert isinstance(cfg, TrainConfig)
    assert (cfg.method, cfg.ablation) == (method, ablation)
    assert isinstance(cfg.action, ActionConfig) and isinstance(cfg.network, NetworkSpec)
    # what each option means
    if ablation == "tp":
        assert cfg.action.kind == "direct3d" and cfg.action.dim == 3
        assert (cfg.action.min_duration, cfg.action.max_duration) == (0.1, 2.0)
    elif method == "camdrl":
        assert cfg.action.kind == "fixed" and cfg.action.fixed_duration == 0.4
    else:
        assert cfg.action.kind == "tp" and cfg.action.tau_tp == 0.4
        assert cfg.action.activation == ("relu" if ablation == "elu" else "elu")
    if ablation == "egae":
        assert cfg.estimator == "td0"
    elif ablation == "smdp":
        assert (cfg.estimator, cfg.gamma) == ("gae", 0.99)
    elif method == "camdrl":
        assert (cfg.estimator, cfg.gamma) == ("gae", 0.99)
    else:
        assert (cfg.estimator, cfg.gamma) == ("egae", 0.975)
    # everything the config names can be built
    transform = cfg.action.transform()
    expected = {"tp": TPSpaceAction, "fixed": FixedDuration, "direct3d": Direct3D}[cfg.action.kind]
    assert type(transform) is expected
    if cfg.action.kind == "tp":
        assert transform.activation == cfg.action.activation
    actor, value = build_networks(cfg)
    td = actor(fake_obs())
    assert td[keys.ACTION].shape == (2, cfg.action.dim)
    assert value(td)[keys.STATE_VALUE].shape == (2, 1)
    est = make_estimator(cfg.estimator, value, cfg.gamma, cfg.lmbda)
    est_type = {"egae": EGAE, "td0": SMDPTD0, "gae": GAE}[cfg.estimator]
    assert isinstance(est, est_type)
    assert isinstance(est, EGAE) == (cfg.estimator == "egae")


@pytest.mark.parametrize("collector", ["sync", "multisync", "ray"])
@pytest.mark.parametrize("preset", ["cpu", "paper"])
def test_preset_and_collector_compose(preset, collector):
    cfg = config_from_hydra(compose(f"preset={preset}", f"collector={collector}"))
    assert cfg.collector == collector
    assert cfg.workers == (1 if collector == "sync" else 2)
    assert cfg.frames_per_batch % (cfg.num_envs * cfg.workers) == 0
    if preset == "paper":  # appendix Table 1: 2000 decisions, 80 full-batch iterations
        assert cfg.frames_per_batch == 2000 and cfg.minibatch_size == 0
        assert cfg.policy_iters == cfg.value_iters == 80
        assert cfg.num_envs * cfg.workers == 20
    else:
        assert cfg.frames_per_batch == 4096 and cfg.max_wall_time == 4800
    actor, value = build_networks(cfg)
    assert actor(fake_obs())[keys.ACTION].shape == (2, 2)


@pytest.mark.parametrize("logger", ["csv", "tensorboard"])
def test_logger_composes(logger, tmp_path):
    cfg = config_from_hydra(compose(f"logger={logger}"))
    assert cfg.logger == logger
    log = make_logger(cfg.logger, tmp_path)
    log.log_scalar("x", 1.5, step=3)
    assert (tmp_path / "logs").is_dir()


def test_make_logger_unknown(tmp_path):
    with pytest.raises(ValueError, match="logger must be one of"):
        make_logger("wandb", tmp_path)


def test_experiment_and_eval_compose():
    cfg = compose("+experiment=ablations")
    assert config_from_hydra(cfg).ablation == "none"
    ev = compose(config="eval")
    assert ev.method == "afst" and ev.episodes == 500 and ev.seed == 100000
    assert list(ev.scenarios) == ["sparse", "dense", "spiral", "zigzag", "hybrid", "spiral_narrow"]
    assert ev.output_dir == "outputs/eval/afst"


def test_eval_config_takes_method_override():
    """conf/ also holds afst-train's method/ group: afst-eval must still read method=... as a
    value (it used to fail with "Could not override 'method'")."""
    ev = compose_eval(["method=dwa", "scenarios=[sparse,dense]", "episodes=10"])
    assert ev.method == "dwa" and ev.episodes == 10
    assert ev.output_dir == "outputs/eval/dwa" and list(ev.scenarios) == ["sparse", "dense"]
    assert compose_eval(["method=afst-elu"]).method == "afst-elu"
    plain = compose(config="eval")
    full = compose_eval([])
    assert {k: v for k, v in full.items() if k != "dwa"} == {
        k: v for k, v in plain.items() if k != "dwa"
    }
    from afst_rl.baselines.dwa import DWAConfig

    assert DWAConfig(**full.dwa) == DWAConfig()  # DWA defaults come from DWAConfig itself
    assert compose_eval(["dwa.predict_time=2.0"]).dwa.predict_time == 2.0


@pytest.mark.parametrize(
    "overrides, match",
    [
        (["num_envs=0"], "num_envs must be a positive integer"),
        (["frames_per_batch=100"], "must be a multiple of num_envs"),
        (["total_frames=-5"], "total_frames must be a positive integer"),
        (["estimator=vtrace"], "estimator must be one of"),
        (["workers=3"], "must be a multiple of num_envs"),
        (["gamma=1.5"], "gamma"),
        (["action.kind=polar"], "action kind"),
        (["+learning_rate=0.1"], "unknown training setting"),
    ],
)
def test_malformed_values_raise(overrides, match):
    with pytest.raises(ValueError, match=match):
        config_from_hydra(compose(*overrides))


def test_train_config_validation_direct():
    with pytest.raises(ValueError, match="num_envs"):
        TrainConfig(num_envs=0)
    with pytest.raises(ValueError, match="multiple"):
        TrainConfig(num_envs=8, workers=3, frames_per_batch=64)
    with pytest.raises(ValueError, match="policy_iters"):
        TrainConfig(policy_iters=1.5)
    with pytest.raises(ValueError, match="collector must be one of"):
        TrainConfig(collector="mpi")
    cfg = TrainConfig(num_envs=8, frames_per_batch=64, network={"channels": [4], "hidden": 8})
    again = TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg and again.network.channels == (4,)


def test_cli_bad_config_returns_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["afst-train"])
    assert train_main(["num_envs=0", f"hydra.run.dir={tmp_path}"]) == 2
    assert "num_envs must be a positive integer" in capsys.readouterr().err
    assert not (tmp_path / "last.pt").exists()


def outcomes_by_hand(env, policy, episodes: int) -> dict[int, tuple[bool, bool, bool]]:
    """(arrived, collided, timed out) of episodes 0 .. episodes-1 of ``env``'s stream (freshly
    seeded), counted here without run_episodes: the env is stepped by hand (torchrl's
    step_and_maybe_reset, the deterministic action) and each episode's outcome is read straight
    from the NavigationEnv's ("next", "arrival" / "collision" / "truncated") at its end, so a
    runner that records the flags wrongly cannot agree with it."""
    base = env.base_env if hasattr(env, "base_env") else env
    n = base.num_envs
    found: dict[int, tuple[bool, bool, bool]] = {}
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes * (base.max_decisions + 1)):
            out, td = env.step_and_maybe_reset(policy(td))
            nxt = out[keys.NEXT]
            flags = [nxt[k].reshape(n) for k in (keys.ARRIVAL, keys.COLLISION, keys.TRUNCATED)]
            assert torch.equal(nxt[keys.TERMINATED].reshape(n), flags[0] | flags[1])
            assert torch.equal(nxt[keys.DONE].reshape(n), flags[0] | flags[1] | flags[2])
            for i in nxt[keys.DONE].reshape(n).nonzero().squeeze(-1).tolist():
                e = int(nxt[keys.EPISODE][i, 0])
                if e < episodes:
                    assert e not in found, f"episode {e} ended twice"
                    found[e] = tuple(bool(f[i]) for f in flags)
            if len(found) == episodes:
                break
    assert sorted(found) == list(range(episodes))
    assert all(sum(o) == 1 for o in found.values()), found
    return found


def counts(outcomes) -> tuple[int, int, int]:
    """How many of ``outcomes`` (arrived, collided, timed out) arrived, collided, timed out."""
    return tuple(sum(o[k] for o in outcomes) for k in range(3))


# ------------------------------------------------------------------------------ training CLI
def test_cli_tiny_training_run(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["afst-train"])
    rc = train_main(
        [
            "num_envs=8",
            "frames_per_batch=64",
            "total_frames=128",
            "policy_iters=1",
            "value_iters=1",
            "minibatch_size=32",
            "eval_every=1",
            "eval_episodes=4",
            "progress=false",
            "threads=1",
            "network.channels=[4,4]",
            "network.hidden=16",
            f"hydra.run.dir={tmp_path}",
        ]
    )
    assert rc == 0
    assert (tmp_path / "last.pt").is_file() and (tmp_path / "config.json").is_file()
    saved_cfg = json.loads((tmp_path / "config.json").read_text())
    assert saved_cfg["run_dir"] == str(tmp_path) and saved_cfg["total_frames"] == 128
    ckpt = torch.load(tmp_path / "last.pt", map_location="cpu", weights_only=True)
    assert ckpt["counters"]["frames"] == 128 and ckpt["counters"]["epoch"] == 2
    assert ckpt["arch"]["action_dim"] == 2 and ckpt["arch"]["network"]["hidden"] == 16
    assert ckpt["version"] == ckpt_mod.CHECKPOINT_VERSION
    # evaluated every epoch: best.pt holds the validation summary
    best = load_checkpoint(tmp_path / "best.pt")
    val = best["validation"]
    assert val["episodes"] == 4
    # ... of best.pt's own weights on the validation episodes (0..3 of seed eval_seed): the
    # episodes run again here give the same outcomes, and every episode has exactly one
    cfg = TrainConfig.from_dict(saved_cfg)

    def validation_env():
        return make_env(
            cfg.scenario, num_envs=4, seed=cfg.eval_seed, action=cfg.action, track_return=False
        )

    best_policy = load_learned(tmp_path / "best.pt").policy
    again = run_episodes(validation_env(), best_policy, 4).records
    assert [r.index for r in again] == [0, 1, 2, 3]
    outcomes = [(r.arrived, r.collided, r.timeout) for r in again]
    assert all(sum(o) == 1 for o in outcomes), outcomes
    # ... and the runner's outcomes are the env's own flags, read here by stepping it by hand
    # (run_episodes on both sides would agree with a runner that swaps arrival and collision)
    by_hand = outcomes_by_hand(validation_env(), best_policy, 4)
    assert outcomes == [by_hand[e] for e in range(4)]
    arrived, collided, timed_out = counts(by_hand.values())
    # (the tiny run's policy collides in all 4: were they all timeouts, a swap of arrival and
    # collision would go unseen here)
    assert timed_out < 4, by_hand
    assert (val["success_rate"], val["collision_rate"], val["timeout_rate"]) == (
        arrived / 4,
        collided / 4,
        timed_out / 4,
    )
    assert best["counters"]["best_success"] == val["success_rate"]
    logged = (tmp_path / "logs" / "train" / "scalars" / "val_success_rate.csv").read_text()
    at = {int(s): float(v) for s, v in (line.split(",") for line in logged.split())}
    assert at[best["counters"]["frames"]] == val["success_rate"]
    # the CSV logger wrote one row per epoch
    rows = (tmp_path / "logs" / "train" / "scalars" / "frames.csv").read_text().split()
    assert [float(r.split(",")[-1]) for r in rows] == [64.0, 128.0]
    # the checkpoint rebuilds a working policy
    loaded = load_learned(tmp_path / "last.pt", expect_method="afst")
    assert loaded.action == ActionConfig() and loaded.name == "afst"
    assert loaded.policy(fake_obs(3))[keys.ACTION].shape == (3, 2)
    with pytest.raises(CheckpointError, match="not 'camdrl'"):
        load_learned(tmp_path / "last.pt", expect_method="camdrl")


# ------------------------------------------------------------------------------ resume
def _interrupt_after(monkeypatch, epochs: int) -> None:
    """Make train() die (as on Ctrl-C / kill) when collecting epoch ``epochs + 1``."""
    real, calls = ppo.batch_stats, {"n": 0}

    def batch_stats(data):
        calls["n"] += 1
        if calls["n"] > epochs:
            raise KeyboardInterrupt
        return real(data)

    monkeypatch.setattr(ppo, "batch_stats", batch_stats)


def _snapshot_start(monkeypatch) -> dict:
    """Record the actor and value weights at the moment the collector is built (after resume)."""
    seen: dict = {}
    real_build, real_collector = ppo.build_networks, loop.make_collector

    def build_networks(cfg):
        actor, seen["value_net"] = real_build(cfg)
        return actor, seen["value_net"]

    def make_collector(cfg, actor, total_frames):
        seen["policy"] = {k: v.clone() for k, v in actor.state_dict().items()}
        seen["value"] = {k: v.clone() for k, v in seen["value_net"].state_dict().items()}
        seen["total_frames"] = total_frames
        return real_collector(cfg, actor, total_frames)

    monkeypatch.setattr(ppo, "build_networks", build_networks)
    monkeypatch.setattr(loop, "make_collector", make_collector)
    return seen


def _assert_same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_multisync_collector_trains_across_worker_processes(tmp_path, monkeypatch):
    """DPPO: two worker processes each hold a batched env; their data stacks on the batch dim.
    The learner's [W * N, T] batch (what EGAE runs along time) has one robot per row, its
    consecutive decisions in order: the step counters and observations follow each other."""
    monkeypatch.setattr(sys, "argv", ["afst-train"])
    seen, real_estimate = [], ppo.estimate_advantage

    def estimate_advantage(data, *args, **kwargs):
        seen.append(data.select(keys.EPISODE, keys.DECISIONS, keys.GOAL, keys.NEXT).clone())
        return real_estimate(data, *args, **kwargs)

    monkeypatch.setattr(ppo, "estimate_advantage", estimate_advantage)
    rc = train_main(
        [
            "collector=multisync",
            "num_envs=4",
            "frames_per_batch=64",
            "total_frames=128",
            "policy_iters=1",
            "value_iters=1",
            "minibatch_size=32",
            "eval_every=100",
            "progress=false",
            "network.channels=[4,4]",
            "network.hidden=16",
            f"hydra.run.dir={tmp_path}",
        ]
    )
    assert rc == 0
    ckpt = torch.load(tmp_path / "last.pt", map_location="cpu", weights_only=True)
    assert ckpt["counters"]["frames"] == 128
    assert ckpt["config"]["workers"] == 2 and ckpt["config"]["collector"] == "multisync"
    assert len(seen) == 2  # one batch per epoch
    for data in seen:
        assert data.batch_size == (2 * 4, 64 // (2 * 4))  # [W * N, T]
        _assert_rows_are_trajectories(data)
    # the two workers' robots run their own episode streams (seeds 0 and 1): the rows of
    # worker 0 (0-3) and worker 1 (4-7) start different tasks
    first = seen[0][:, 0]
    assert not torch.equal(first[:4][keys.GOAL], first[4:][keys.GOAL])


def _assert_rows_are_trajectories(data) -> None:
    """Each row r of the [R, T] ``data`` is one robot's decisions t = 0..T-1 in order: the
    decision counter after step t is the one before it plus 1, and the observation and counters
    before step t + 1 are those after step t, except after a step that ended an episode (the
    reset starts the next one at decision 0)."""
    done = data[keys.NEXT, keys.DONE].squeeze(-1)
    before = data[keys.DECISIONS].squeeze(-1)
    after = data[keys.NEXT, keys.DECISIONS].squeeze(-1)
    rows, steps = done.shape
    assert torch.equal(after, before + 1)
    for r in range(rows):
        for t in range(steps - 1):
            if done[r, t]:
                assert before[r, t + 1] == 0, (r, t)
                assert data[keys.EPISODE][r, t + 1] != data[keys.EPISODE][r, t], (r, t)
            else:
                assert before[r, t + 1] == after[r, t], (r, t)
                assert data[keys.EPISODE][r, t + 1] == data[keys.EPISODE][r, t], (r, t)
                torch.testing.assert_close(
                    data[keys.GOAL][r, t + 1], data[keys.NEXT, keys.GOAL][r, t], rtol=0, atol=0
                )


def test_row_check_catches_a_batch_stacked_the_wrong_way():
    """_assert_rows_are_trajectories rejects a [W * N, T] batch whose rows mix robots or
    steps: the same robots' data laid out time-major (reshaped without permuting)."""
    n, t = 4, 6
    decisions = torch.arange(t).repeat(n, 1)  # robot r at step s: s decisions before
    goal = torch.stack([torch.arange(n).unsqueeze(-1) * 1000.0 + torch.arange(t + 1)] * 2, -1)
    good = TensorDict(
        {
            keys.EPISODE: torch.arange(n).repeat_interleave(t).reshape(n, t, 1),
            keys.DECISIONS: decisions.unsqueeze(-1),
            keys.GOAL: goal[:, :-1],
            keys.NEXT: {
                keys.DONE: torch.zeros(n, t, 1, dtype=torch.bool),
                keys.DECISIONS: (decisions + 1).unsqueeze(-1),
                keys.GOAL: goal[:, 1:],
            },
        },
        batch_size=[n, t],
    )
    _assert_rows_are_trajectories(good)
    with pytest.raises(AssertionError):
        _assert_rows_are_trajectories(good.transpose(0, 1).contiguous().reshape(n, t))


def test_killed_run_resumes_with_counters(tmp_path, monkeypatch):
    run = tmp_path / "run"
    with monkeypatch.context() as m:
        _interrupt_after(m, epochs=2)
        with pytest.raises(KeyboardInterrupt):
            train(tiny_config(run, total_frames=64 * 4))
    saved = load_checkpoint(run / "last.pt")
    assert saved["counters"]["epoch"] == 2 and saved["counters"]["frames"] == 128
    assert not list(run.glob("*.tmp"))

    seen = _snapshot_start(monkeypatch)
    result = train(tiny_config(run, total_frames=64 * 4, resume=str(run / "last.pt")))
    # the resumed run starts from the saved weights and collects only what is left
    _assert_same_state(seen["policy"], saved["policy"])
    _assert_same_state(seen["value"], saved["value"])
    assert seen["total_frames"] == 128
    assert result["epoch"] == 4 and result["frames"] == 256
    assert result["wall_time"] >= saved["counters"]["wall_time"]
    final = load_checkpoint(run / "last.pt")
    assert final["counters"]["epoch"] == 4 and final["counters"]["frames"] == 256
    # the optimisers continue too: 2 minibatches per epoch, 4 epochs
    steps = {int(s["step"]) for s in final["policy_opt"]["state"].values()}
    assert steps == {8}
    assert any(not torch.equal(final["policy"][k], saved["policy"][k]) for k in saved["policy"])


def test_resume_when_finished_returns_saved_counters(tmp_path):
    run = tmp_path / "run"
    first = train(tiny_config(run, total_frames=128))
    assert (first["epoch"], first["frames"]) == (2, 128)
    saved = load_checkpoint(run / "last.pt")
    before = (run / "last.pt").read_bytes()
    again = train(tiny_config(run, total_frames=128, resume=str(run / "last.pt")))
    assert again == saved["counters"]
    assert (run / "last.pt").read_bytes() == before  # nothing retrained or rewritten


def test_save_checkpoint_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "ck" / "last.pt"
    save_checkpoint(path, {"policy": {"w": torch.ones(3)}, "arch": {}, "counters": {"frames": 1}})
    before = path.read_bytes()

    def dies_mid_write(obj, f, *args, **kwargs):
        f.write(b"\x80partial")
        raise KeyboardInterrupt  # a kill while torch.save writes

    monkeypatch.setattr(torch, "save", dies_mid_write)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(path, {"policy": {"w": torch.zeros(3)}, "arch": {}, "counters": {}})
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == ["last.pt"]  # no temp file left
    loaded = load_checkpoint(path)
    assert torch.equal(loaded["policy"]["w"], torch.ones(3)) and loaded["counters"]["frames"] == 1


# ------------------------------------------------------------------------------ checkpoint errors
def _write_checkpoint(path, cfg: TrainConfig, weights_cfg: TrainConfig | None = None):
    """A checkpoint as train() writes it, with the networks of ``weights_cfg`` (default: cfg)."""
    torch.manual_seed(0)
    actor, value = build_networks(weights_cfg or cfg)
    return save_checkpoint(
        path,
        {
            "arch": {
                "method": cfg.method,
                "action_dim": cfg.action.dim,
                "network": cfg.network.to_dict(),
            },
            "config": cfg.to_dict(),
            "policy": actor.state_dict(),
            "value": value.state_dict(),
            "counters": {"epoch": 0, "frames": 0},
        },
    )


def test_mismatched_architecture_is_a_clear_error(tmp_path):
    big = TrainConfig(num_envs=8, frames_per_batch=64, network=NetworkSpec(hidden=128))
    small = TrainConfig(num_envs=8, frames_per_batch=64, network=NetworkSpec(hidden=64))
    path = _write_checkpoint(tmp_path / "big.pt", big)
    ckpt = load_checkpoint(path)
    actor, value = build_networks(small)
    with pytest.raises(CheckpointError, match="architecture differs") as err:
        load_state(actor, ckpt["policy"], "policy", path)
    assert "policy network" in str(err.value) and str(path) in str(err.value)
    with pytest.raises(CheckpointError, match="value network: the architecture differs"):
        load_state(value, ckpt["value"], "value", path)
    # a -2D-to-3D policy is not a TP-space one either
    tp3 = TrainConfig(num_envs=8, frames_per_batch=64, action=ActionConfig(kind="direct3d"))
    actor3, _ = build_networks(tp3)
    with pytest.raises(CheckpointError, match="architecture"):
        load_state(actor3, ckpt["policy"], "policy", path)
    # a checkpoint whose stored config does not fit its weights
    lying = _write_checkpoint(tmp_path / "lying.pt", small, weights_cfg=big)
    with pytest.raises(CheckpointError, match="architecture"):
        load_learned(lying)
    # the matching config loads fine
    assert load_learned(path).config["network"]["hidden"] == 128


def test_resume_into_other_architecture_fails_clearly(tmp_path):
    path = _write_checkpoint(
        tmp_path / "big.pt", tiny_config(tmp_path, network=NetworkSpec(hidden=128))
    )
    cfg = tiny_config(tmp_path / "run", network=NetworkSpec(hidden=64), resume=str(path))
    with pytest.raises(CheckpointError, match="architecture differs"):
        train(cfg)


def test_missing_or_foreign_checkpoint(tmp_path):
    with pytest.raises(CheckpointError, match="checkpoint not found"):
        load_checkpoint(tmp_path / "nope.pt")
    with pytest.raises(CheckpointError, match="not found"):
        load_learned(tmp_path / "nope.pt")
    torch.save([1, 2, 3], tmp_path / "list.pt")
    with pytest.raises(CheckpointError, match="not an afst_rl checkpoint"):
        load_checkpoint(tmp_path / "list.pt")
    torch.save({"weights": torch.ones(2)}, tmp_path / "dict.pt")
    with pytest.raises(CheckpointError, match="not an afst_rl checkpoint"):
        load_learned(tmp_path / "dict.pt")
    (tmp_path / "junk.pt").write_bytes(b"this is not a zip file")
    with pytest.raises(CheckpointError, match="junk.pt' is not a checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
    with pytest.raises(CheckpointError):
        load_checkpoint(tmp_path)  # a folder


# ------------------------------------------------------------------------------ eval CLI
SHIPPED_AFST = Path(__file__).parents[1] / "checkpoints" / "afst.pt"
# Test episodes 0-7 of seed 100006 where the shipped AFST policy succeeds in some and fails in
# others (sparse and dense: 7 arrivals and a collision each; the first seed from 100003 with
# both mixed), so a success rate of 0 or 1 cannot pass for the right one.
EVAL_SEED, EVAL_EPISODES = 100006, 8


def test_eval_cli_learned_method(tmp_path, monkeypatch, capsys):
    out = tmp_path / "eval"
    monkeypatch.setattr(sys, "argv", ["afst-eval"])
    argv = ["method=afst", f"checkpoint={SHIPPED_AFST}", "scenarios=[sparse,dense]"]
    argv += [f"episodes={EVAL_EPISODES}", f"seed={EVAL_SEED}", "threads=1"]
    threads = torch.get_num_threads()
    try:
        rc = eval_main([*argv, "num_envs=2", "figures=1", f"output_dir={out}"])
    finally:
        torch.set_num_threads(threads)
    assert rc == 0
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["method"], r["scenario"], r["episodes"]) for r in rows] == [
        ("afst", "sparse", str(EVAL_EPISODES)),
        ("afst", "dense", str(EVAL_EPISODES)),
    ]
    md = (out / "results.md").read_text()
    assert "| Metric | Method | Sparse | Dense | Average |" in md
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "dense_000.png",
        "sparse_000.png",
    ]
    # the CLI's rates are the fractions of the episodes' own outcomes, counted here from the
    # same episodes run directly, by run_episodes and by hand (16 robots: the CLI pads its 2 to
    # 16, and its fp64 forward, so each robot's actions are the same bit for bit on any CPU)
    loaded = load_learned(SHIPPED_AFST, precision="fp64")
    for row in rows:

        def episodes_env(scenario=row["scenario"]):
            return make_env(
                scenario, num_envs=16, seed=EVAL_SEED, action=loaded.action, track_return=False
            )

        records = run_episodes(episodes_env(), loaded.policy, EVAL_EPISODES).records
        assert [r.index for r in records] == list(range(EVAL_EPISODES))
        # the outcomes counted independently: the same episodes stepped by hand, the env's own
        # arrival / collision / truncation flags (not the runner's records, which a runner that
        # swaps arrival and collision would write swapped on both sides)
        by_hand = outcomes_by_hand(episodes_env(), loaded.policy, EVAL_EPISODES)
        assert [(r.arrived, r.collided, r.timeout) for r in records] == [
            by_hand[e] for e in range(EVAL_EPISODES)
        ], row["scenario"]
        arrived, collided, timed_out = counts(by_hand.values())
        assert 0 < arrived < EVAL_EPISODES, (row["scenario"], arrived)
        assert float(row["success_rate"]) == arrived / EVAL_EPISODES
        assert float(row["collision_rate"]) == collided / EVAL_EPISODES
        assert float(row["timeout_rate"]) == timed_out / EVAL_EPISODES
        arrivals = [r for r in records if r.arrived]
        reach = sum(r.sim_time for r in arrivals) / len(arrivals)
        assert float(row["reach_time"]) == pytest.approx(reach, rel=1e-6)
    # errors: a learned method without its checkpoint, the wrong method for a checkpoint
    capsys.readouterr()
    assert (
        eval_main(["method=afst", f"checkpoint={tmp_path / 'nope.pt'}", f"output_dir={out}"]) == 2
    )
    assert "checkpoint not found" in capsys.readouterr().err
    assert eval_main(["method=camdrl", f"checkpoint={SHIPPED_AFST}", f"output_dir={out}"]) == 2
    assert "holds a 'afst' policy" in capsys.readouterr().err
    assert eval_main(["episodes=0", f"output_dir={out}"]) == 2


# ------------------------------------------------------------------------------ evaluation runner
def goal_seeker(td):
    """Deterministic scripted raw TP action: turn towards the goal, drive moderately fast."""
    goal = td[keys.GOAL]
    bearing = torch.atan2(goal[..., 1], goal[..., 0])
    v_raw = torch.full_like(bearing, 0.3)
    return td.set(keys.ACTION, torch.stack([v_raw, 0.6 * bearing], dim=-1))


def outcome(r: EpisodeRecord):
    return (r.index, r.arrived, r.collided, r.timeout, r.decisions)


def test_run_episodes_reproducible_and_batch_independent():
    def run(num_envs, seed=100):
        env = make_env("sparse", num_envs=num_envs, seed=seed, track_return=False)
        return run_episodes(env, goal_seeker, 6, record_paths=2)

    a, b, c = run(2), run(2), run(3)
    assert a.episodes == 6 and [r.index for r in a.records] == list(range(6))
    for x, y in [(a, b), (a, c)]:
        assert [outcome(r) for r in x.records] == [outcome(r) for r in y.records]
        for rx, ry in zip(x.records, y.records, strict=True):
            assert rx.sim_time == pytest.approx(ry.sim_time, rel=1e-5, abs=1e-6)
            assert rx.path_length == pytest.approx(ry.path_length, rel=1e-5, abs=1e-6)
    for name in ("success_rate", "collision_rate", "timeout_rate", "decisions"):
        x, y = getattr(a, name), getattr(b, name)  # decisions: NaN when no episode arrives
        assert x == y or (math.isnan(x) and math.isnan(y))
    assert a.reach_time == b.reach_time or (math.isnan(a.reach_time) and math.isnan(b.reach_time))
    # the summary is the mean over the records
    assert a.success_rate == sum(r.arrived for r in a.records) / 6
    assert a.collision_rate + a.success_rate + a.timeout_rate == pytest.approx(1.0)
    # recorded paths: planning poses from the episode's start, one command per decision
    scenario = make_scenario("sparse")
    for r in a.records[:2]:
        assert r.poses.shape == (r.decisions + 1, 3) and r.commands.shape == (r.decisions, 3)
        start = scenario.episode(100, r.index).start
        assert r.poses[0].tolist() == pytest.approx(start.tolist(), abs=1e-5)
        assert r.commands[:, 2].sum() == pytest.approx(r.sim_time, rel=1e-4, abs=1e-5)
    assert all(r.poses is None for r in a.records[2:])
    # another episode stream gives other episodes
    other = run(2, seed=7)
    assert [(r.sim_time, r.path_length) for r in other.records] != [
        (r.sim_time, r.path_length) for r in a.records
    ]


def test_run_episodes_with_td_module_policy_and_progress():
    from tensordict.nn import TensorDictModule

    policy = TensorDictModule(
        lambda goal: torch.stack(
            [torch.full_like(goal[..., 0], 0.3), 0.6 * torch.atan2(goal[..., 1], goal[..., 0])], -1
        ),
        in_keys=[keys.GOAL],
        out_keys=[keys.ACTION],
    )
    seen = []
    env = make_env("sparse", num_envs=3, seed=100, track_return=False)
    s = run_episodes(env, policy, 4, progress=seen.append)
    ref = run_episodes(make_env("sparse", num_envs=2, seed=100, track_return=False), goal_seeker, 4)
    assert [outcome(r) for r in s.records] == [outcome(r) for r in ref.records]
    assert seen == sorted(seen) and seen[-1] == 4


def test_eval_summary_from_records():
    recs = [
        EpisodeRecord(0, True, False, False, 10.0, 5.0, 20, 0.01),
        EpisodeRecord(1, False, True, False, 3.0, 1.0, 6, 0.03),
        EpisodeRecord(2, True, False, False, 20.0, 9.0, 40, 0.02),
        EpisodeRecord(3, False, False, True, 80.0, 2.0, 200, 0.04),
    ]
    s = EvalSummary.from_records(recs)
    assert (s.success_rate, s.collision_rate, s.timeout_rate) == (0.5, 0.25, 0.25)
    assert (s.reach_time, s.trajectory_length, s.decisions) == (15.0, 7.0, 30.0)
    assert s.planning_time == pytest.approx(0.025)
    none = EvalSummary.from_records(recs[1:2])
    assert none.success_rate == 0.0 and math.isnan(none.reach_time)


# ------------------------------------------------------------------------------ tables
def _row(method, scenario, sr, rt, **kw):
    row = dict(
        method=method,
        scenario=scenario,
        episodes=10,
        success_rate=sr,
        reach_time=rt,
        trajectory_length=rt / 2 if not math.isnan(rt) else math.nan,
        decisions=12.0,
        planning_time=0.0015,
        collision_rate=1 - sr,
        timeout_rate=0.0,
        wall_s=1.0,
    )
    row.update(kw)
    return row


def test_tables_csv_and_markdown(tmp_path):
    rows = [
        _row("afst", "sparse", 0.9, 12.0),
        _row("afst", "dense", 0.5, 20.0),
        _row("dwa", "sparse", 0.4, 30.0),
        _row("dwa", "dense", 0.0, math.nan),
    ]
    path = write_csv(rows, tmp_path / "out" / "results.csv")
    with path.open() as f:
        back = list(csv.DictReader(f))
    assert len(back) == 4 and list(back[0]) == list(COLUMNS)
    assert [(r["method"], r["scenario"]) for r in back] == [
        (r["method"], r["scenario"]) for r in rows
    ]
    assert float(back[0]["success_rate"]) == 0.9 and math.isnan(float(back[3]["reach_time"]))
    assert "wall_s" not in back[0]

    md = markdown_table(rows)
    lines = md.strip().splitlines()
    assert lines[0] == "| Metric | Method | Sparse | Dense | Average |"
    assert len(lines) == 2 + 7 * 2  # header, rule, 7 metrics x 2 methods
    cells = {
        (line.split("|")[1].strip() or None, line.split("|")[2].strip()): line for line in lines[2:]
    }
    sr_afst = cells[("Success rate (SR)", "afst")].split("|")
    assert [c.strip() for c in sr_afst[3:6]] == ["0.900", "0.500", "0.700"]
    rt_lines = [ln for ln in lines if "Reach time" in ln]
    assert [c.strip() for c in rt_lines[0].split("|")[3:6]] == ["12.0", "20.0", "16.0"]
    rt_dwa = lines[lines.index(rt_lines[0]) + 1].split("|")
    assert rt_dwa[2].strip() == "dwa"
    assert [c.strip() for c in rt_dwa[3:6]] == ["30.0", "/", "/"]  # NaN and its average -> '/'
    plan = [ln for ln in lines if "Planning time" in ln][0].split("|")
    assert plan[3].strip() == "1.50"  # seconds -> ms


def test_tables_one_row_per_scenario():
    rows = [_row("afst", s, 0.5, 10.0) for s in ("sparse", "dense", "spiral", "zigzag", "hybrid")]
    md = markdown_table(rows)
    head = md.splitlines()[0]
    assert head.count("|") == 5 + 4
    for s in ("Sparse", "Dense", "Spiral", "Zigzag", "Hybrid"):
        assert f" {s} " in head


def test_the_average_takes_the_papers_five_and_spiral_narrow_stays_beside():
    from afst_rl.evaluation.tables import average_note, paper_average

    srs = {"sparse": 1.0, "dense": 0.8, "spiral": 0.0, "zigzag": 0.4, "hybrid": 0.3}
    rows = [_row("afst", s, sr, 10.0) for s, sr in {**srs, "spiral_narrow": 0.9}.items()]
    assert paper_average(rows) == list(srs)
    sr_line = markdown_table(rows, average_over=paper_average(rows)).splitlines()[2].split("|")
    assert [c.strip() for c in sr_line[3:10]] == [
        *(f"{v:.3f}" for v in srs.values()),
        "0.900",
        "0.500",  # (1.0 + 0.8 + 0.0 + 0.4 + 0.3) / 5, without spiral_narrow's 0.9
    ]
    assert "spiral_narrow beside it" in average_note(rows) and "not the paper's" in average_note(
        rows
    )
    only_ours = [_row("afst", "dynamic", 0.5, 1.0)]
    assert paper_average(only_ours) is None and average_note(only_ours) == ""
    assert average_note(rows[:5]) == ""


# ------------------------------------------------------------------------------ learning (slow)
@pytest.mark.slow
def test_short_training_improves_success(tmp_path):
    """About 30k decisions of PPO + EGAE on sparse lift validation success well above the
    untrained policy's (which drives straight into the first obstacle: success ~0)."""
    cfg = TrainConfig(
        run_dir=str(tmp_path / "run"),
        scenario="sparse",
        num_envs=64,
        frames_per_batch=2048,
        total_frames=32768,
        policy_lr=1e-3,
        value_lr=3e-3,
        policy_iters=3,
        value_iters=3,
        minibatch_size=256,
        eval_every=1000,
        eval_episodes=50,
        checkpoint_every=1000,
        progress=False,
        threads=1,
    )
    seed_everything(cfg.seed)
    initial, _ = build_networks(cfg)
    before = evaluate_validation(cfg, initial)
    result = train(cfg)
    assert result["frames"] == 32768
    trained = load_learned(tmp_path / "run" / "last.pt").policy
    after = evaluate_validation(cfg, trained)
    assert after.episodes == before.episodes == 50
    assert after.success_rate > before.success_rate + 0.25, (before, after)


def test_multisync_workers_take_new_weights_only_when_published(tmp_path):
    """Worker policies follow the learner's weights at update_policy_weights_() and not before:
    an in-place change of the learner's weights without publishing leaves the workers' actions
    (their Gaussian ``loc``) those of the old weights."""
    cfg = tiny_config(tmp_path, collector="multisync", workers=2, num_envs=4, frames_per_batch=64)
    actor, _ = build_networks(cfg)
    obs_keys = observation_keys(cfg.network)

    def loc_of(policy, data):
        with torch.no_grad():
            return policy(data.select(*obs_keys).clone())[keys.LOC]

    collector = make_collector(cfg, actor, 64 * 3)
    try:
        batches = iter(collector)
        first = next(batches)
        old = copy.deepcopy(actor)
        assert torch.allclose(first[keys.LOC], loc_of(old, first), atol=1e-5)
        with torch.no_grad():
            for p in actor.parameters():
                p.add_(0.1)
        unpublished = next(batches)
        assert torch.allclose(unpublished[keys.LOC], loc_of(old, unpublished), atol=1e-5)
        assert not torch.allclose(unpublished[keys.LOC], loc_of(actor, unpublished), atol=1e-3)
        collector.update_policy_weights_()
        published = next(batches)
        assert torch.allclose(published[keys.LOC], loc_of(actor, published), atol=1e-5)
    finally:
        collector.shutdown()
