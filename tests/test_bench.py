"""afst-bench: the simulator and training benchmarks run and say what they count (--json)."""

from __future__ import annotations

import json
import sys
import time

import pytest

from afst_rl import keys
from afst_rl.cli import bench
from afst_rl.cpu import resolve_threads


def _json_rows(capsys) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]


class FakeClock:
    """A perf_counter that only moves when the test says so (simulated work), so every rate the
    benchmarks report has an exact expected value."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now

    def module(self):
        """A stand-in for the ``time`` module: this clock's perf_counter, the rest the real one."""
        clock = self

        class FakeTime:
            perf_counter = staticmethod(clock.perf_counter)

            def __getattr__(self, name):
                return getattr(time, name)

        return FakeTime()


def _fake_time(monkeypatch, clock: FakeClock, prefix: str) -> None:
    """Every loaded module named ``prefix``* that uses ``time`` reads ``clock`` instead."""
    for name, module in list(sys.modules.items()):
        if name.startswith(prefix) and getattr(module, "time", None) is time:
            monkeypatch.setattr(module, "time", clock.module())


STEP_S = 1 / 64  # simulated cost of one batched step [s] (binary fractions: exact sums)
RESET_S = 1 / 16  # ... and of starting one robot's episode [s]


def test_simulator_bench_against_counted_steps_and_resets(capsys, monkeypatch):
    """The simulator bench on a fake clock where a step costs STEP_S and a robot's reset
    RESET_S: its rates are those of the steps, resets and simulated seconds counted in the env
    itself over the timed window (from the bench's first reading of the clock for timing)."""
    from afst_rl.envs import NavigationEnv
    from afst_rl.evaluation import bench as sim_bench

    clock = FakeClock()
    envs = []

    class CountingEnv(NavigationEnv):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.counted_timing = False  # set when bench_env first reads the clock to time
            self.counted_steps = self.counted_resets = 0
            self.counted_sim_time = 0.0
            self.counted_wall = 0.0
            self.counted_last_cost = 0.0
            envs.append(self)

        def _step(self, tensordict):
            out = super()._step(tensordict)
            clock.now += STEP_S
            if self.counted_timing:
                self.counted_steps += 1
                self.counted_sim_time += float(out[keys.DURATION].sum())
                self.counted_wall += STEP_S
                self.counted_last_cost = STEP_S
            return out

        def _begin_episodes(self, idx):
            super()._begin_episodes(idx)
            clock.now += RESET_S * idx.numel()
            if self.counted_timing:
                self.counted_resets += idx.numel()
                self.counted_wall += RESET_S * idx.numel()
                self.counted_last_cost += RESET_S * idx.numel()

    def perf_counter() -> float:
        if sys._getframe(1).f_code.co_name == "bench_env" and envs:
            envs[-1].counted_timing = True  # the start of the timed loop (or its checks, its end)
        return clock.now

    clock.perf_counter = perf_counter
    monkeypatch.setattr(sim_bench, "NavigationEnv", CountingEnv)
    _fake_time(monkeypatch, clock, "afst_rl.evaluation.bench")
    seconds = 1.0
    bench(["--json", "--sizes", "2", "4", "--seconds", str(seconds), "--threads", "1"])
    rows = _json_rows(capsys)
    assert [r["num_envs"] for r in rows] == [2, 4] and [e.num_envs for e in envs] == [2, 4]
    for r, env in zip(rows, envs, strict=True):
        n = env.num_envs
        assert r["mode"] == "mode1"
        assert env.counted_resets > 0, "no episode ended in the timed window: reset_ms is untested"
        # timed for the first whole step that reaches ``seconds``
        assert env.counted_wall >= seconds > env.counted_wall - env.counted_last_cost
        assert r["decisions_per_s"] == pytest.approx(
            env.counted_steps * n / env.counted_wall, rel=1e-12
        )
        assert r["step_decisions_per_s"] == pytest.approx(n / STEP_S, rel=1e-12)
        assert r["step_ms"] == pytest.approx(1e3 * STEP_S, rel=1e-12)
        assert r["reset_ms"] == pytest.approx(1e3 * RESET_S, rel=1e-12)
        assert r["reset_share"] == pytest.approx(
            env.counted_resets * RESET_S / env.counted_wall, rel=1e-12
        )
        assert r["sim_s_per_wall_s"] == pytest.approx(
            env.counted_sim_time / env.counted_wall, rel=1e-6
        )


def test_training_bench_against_the_phases_it_times(capsys, monkeypatch):
    """The training bench on a fake clock where each phase of an epoch costs a known, per-epoch
    different time: an env step of epoch e costs e * COLLECT_S, EGAE ADVANTAGE_S, a policy
    minibatch POLICY_S, a value minibatch VALUE_S, and every logged scalar LOG_S (bookkeeping,
    which the throughput leaves out). The reported figures are the means over the timed epochs
    (after the warm-up one) of what these costs and the counted steps and minibatches give."""
    from torchrl.record.loggers.csv import CSVLogger

    from afst_rl.envs import NavigationEnv
    from afst_rl.training import ppo

    collect_s, advantage_s, policy_s, value_s, log_s = 1 / 256, 1 / 32, 1 / 16, 1 / 64, 1 / 8
    clock = FakeClock()
    epochs: list[dict] = []  # what each epoch did, counted here
    actor_params: set[int] = set()

    def current() -> dict:
        if not epochs or "advantage" in epochs[-1]:
            epochs.append({"steps": 0, "policy": 0, "value": 0})
        return epochs[-1]

    real_step = NavigationEnv._step

    def step(self, tensordict):
        current()["steps"] += 1
        clock.now += len(epochs) * collect_s
        return real_step(self, tensordict)

    real_build = ppo.build_networks

    def build_networks(cfg):
        actor, value = real_build(cfg)
        actor_params.update(id(p) for p in actor.parameters())
        return actor, value

    real_estimate = ppo.estimate_advantage

    def estimate_advantage(*args, **kwargs):
        current()["advantage"] = True
        clock.now += advantage_s
        return real_estimate(*args, **kwargs)

    real_update = ppo._update

    def minibatch(optimizer, loss, params, max_norm):
        phase = "policy" if id(params[0]) in actor_params else "value"
        epochs[-1][phase] += 1
        clock.now += policy_s if phase == "policy" else value_s
        return real_update(optimizer, loss, params, max_norm)

    real_log = CSVLogger.log_scalar

    def log_scalar(self, *args, **kwargs):
        clock.now += log_s
        return real_log(self, *args, **kwargs)

    monkeypatch.setattr(NavigationEnv, "_step", step)
    monkeypatch.setattr(ppo, "build_networks", build_networks)
    monkeypatch.setattr(ppo, "estimate_advantage", estimate_advantage)
    monkeypatch.setattr(ppo, "_update", minibatch)
    monkeypatch.setattr(CSVLogger, "log_scalar", log_scalar)
    _fake_time(monkeypatch, clock, "afst_rl.training")

    tiny = ["num_envs=8", "frames_per_batch=64", "minibatch_size=32", "network.hidden=16"]
    tiny += ["policy_iters=2", "value_iters=3"]
    bench(["--train", "--json", "--epochs", "2", "--threads", "1", "--no-profile", *tiny])
    (row,) = _json_rows(capsys)
    assert (row["num_envs"], row["frames_per_batch"], row["minibatch_size"]) == (8, 64, 32)
    # by hand: 64 decisions of 8 robots are 8 steps; 2 (3) passes of 2 minibatches of 32
    assert epochs == [{"steps": 8, "policy": 4, "value": 6, "advantage": True}] * 3
    timed = [
        {
            "collect_s": e * collect_s * 8,
            "advantage_s": advantage_s,
            "policy_s": 4 * policy_s,
            "value_s": 6 * value_s,
        }
        for e in (2, 3)  # epoch 1 is the warm-up
    ]
    for k in ("collect_s", "advantage_s", "policy_s", "value_s"):
        assert row[k] == pytest.approx(sum(t[k] for t in timed) / 2, rel=1e-12), k
    epoch_s = [sum(t.values()) for t in timed]
    assert row["epoch_s"] == pytest.approx(sum(epoch_s) / 2, rel=1e-12)
    assert row["passes_s"] == pytest.approx(4 * policy_s + 6 * value_s, rel=1e-12)
    assert row["decisions_per_s"] == pytest.approx(sum(64 / s for s in epoch_s) / 2, rel=1e-12)


def test_scale_passes_by_hand():
    """2 + 1 passes measured (policy 0.8 s, value 0.3 s per epoch): 10 + 10 passes cost
    0.4 s x 10 + 0.3 s x 10 = 7 s, plus collect 0.5 s and EGAE 0.1 s: 4096 / 7.6 s."""
    from afst_rl.training.bench import scale_passes

    measured = {
        "collect_s": 0.5,
        "advantage_s": 0.1,
        "policy_s": 0.8,
        "value_s": 0.3,
        "policy_iters": 2,
        "value_iters": 1,
        "frames_per_batch": 4096,
    }
    out = scale_passes(measured, 10, 10)
    assert out["passes_s"] == pytest.approx(7.0)
    assert out["epoch_s"] == pytest.approx(7.6)
    assert out["decisions_per_s"] == pytest.approx(4096 / 7.6)


def test_bench_overrides_need_train():
    with pytest.raises(SystemExit):
        bench(["num_envs=8"])


def test_resolve_threads(monkeypatch):
    monkeypatch.setattr("afst_rl.cpu.available_cores", lambda: 4)
    assert resolve_threads(0, 1) == 4
    assert resolve_threads(0, 3) == 1  # workers x threads <= cores
    assert resolve_threads(0, 8) == 1
    assert resolve_threads(3, 2) == 3  # an explicit threads= wins
    with pytest.raises(ValueError, match="threads must be an integer >= 0"):
        resolve_threads(-1)
