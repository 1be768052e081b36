"""Training never draws the evaluation episodes: worker w of a run with seed s trains on the
stream 1000 * s + w, and a config whose streams include the validation stream (10000, or the
run's eval_seed) or the test stream (100000) is refused by name; every other seed keeps its
streams (earlier runs stay reproducible)."""

from __future__ import annotations

import pytest

import afst_rl.training.collect as collect
from afst_rl.training.cli import main as train_main
from afst_rl.training.ppo import PPOConfig
from afst_rl.training.run import TrainConfig

VALIDATION, TEST = 10_000, 100_000  # the streams of the validation and test episodes


def _collected_streams(cfg, monkeypatch) -> list[int]:
    """The seeds of the envs make_collector would build for ``cfg`` (no env is built)."""
    built = {}

    def record(factories, *args, **kwargs):
        built["seeds"] = [f.keywords["seed"] for f in factories]

    monkeypatch.setattr(collect, "MultiSyncCollector", record)
    monkeypatch.setattr(collect, "Collector", lambda env, *a, **k: built.setdefault("env", env))
    monkeypatch.setattr(collect, "make_env", lambda **kwargs: kwargs["seed"])
    collect.make_collector(cfg, None, cfg.frames_per_batch)
    return built.get("seeds", [built.get("env")])


@pytest.mark.parametrize("seed, stream", [(10, VALIDATION), (100, TEST)])
def test_a_seed_that_trains_on_evaluation_episodes_is_refused(seed, stream):
    with pytest.raises(ValueError) as err:
        TrainConfig(seed=seed)
    message = str(err.value)
    assert f"seed={seed} would train on the" in message and f"= {stream}" in message
    assert "pick another seed (e.g. seed=" in message
    suggested = int(message.rsplit("seed=", 1)[1].rstrip(")"))
    TrainConfig(seed=suggested)  # the suggestion is accepted


def test_every_other_seed_keeps_its_streams(monkeypatch):
    """Seeds 0..120 but 10 and 100 are accepted and train on 1000 * seed + worker, as before."""
    for seed in sorted(set(range(121)) - {10, 100}):
        cfg = TrainConfig(seed=seed, num_envs=8, frames_per_batch=64)
        assert _collected_streams(cfg, monkeypatch) == [1000 * seed]
    cfg = PPOConfig(seed=3, collector="multisync", workers=4, num_envs=2, frames_per_batch=64)
    assert _collected_streams(cfg, monkeypatch) == [3000, 3001, 3002, 3003]


def test_the_refusal_covers_every_worker(monkeypatch):
    """Worker 1000 of seed 9 (workers=1001) draws stream 10000, of seed 99 stream 100000; 1000
    workers stop short of it. In-process collection (collector=sync) runs worker 0 only."""
    big = dict(collector="multisync", num_envs=1, frames_per_batch=1001)
    for seed, stream in ((9, VALIDATION), (99, TEST)):
        with pytest.raises(ValueError, match=f"its worker 1000 .*= {stream}; pick another seed"):
            TrainConfig(seed=seed, workers=1001, **big)
    accepted = TrainConfig(seed=9, workers=1000, **{**big, "frames_per_batch": 1000})
    assert max(_collected_streams(accepted, monkeypatch)) == VALIDATION - 1
    in_process = TrainConfig(seed=9, workers=1001, **{**big, "collector": "sync"})
    assert _collected_streams(in_process, monkeypatch) == [9000]


def test_the_runs_own_eval_seed_is_an_evaluation_stream_too(monkeypatch):
    cfg = dict(collector="multisync", workers=3, num_envs=2, frames_per_batch=6)
    streams = _collected_streams(PPOConfig(seed=8, **cfg), monkeypatch)
    for stream in streams:  # each worker's stream, worker 0 to 2
        with pytest.raises(ValueError, match=f"eval_seed={stream}"):
            PPOConfig(seed=8, eval_seed=stream, **cfg)
    PPOConfig(seed=8, eval_seed=max(streams) + 1, **cfg)
    with pytest.raises(ValueError, match="eval_seed=0"):
        TrainConfig(eval_seed=0)  # seed 0 trains on stream 0


def test_afst_train_prints_one_error_line(tmp_path, capsys, monkeypatch):
    import afst_rl.training.train as train_module

    def no_training(cfg):  # a config that got through would train: never here
        raise AssertionError(f"afst-train accepted seed={cfg.seed}")

    monkeypatch.setattr(train_module, "train", no_training)
    assert train_main(["seed=100", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert len(err) == 1 and "seed=100 would train on the test stream 100000" in err[0]
    assert not (tmp_path / "run" / "config.json").exists()
