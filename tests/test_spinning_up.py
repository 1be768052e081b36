"""The paper's optimiser is Spinning Up's PPO (issue 34): each piece as its own setting, checked
against hand-written loops on a tiny recorded batch, the epoch diagnostics in the logs, the
per-decision penalty at every tau_TP, and forks that keep Adam's state."""

from __future__ import annotations

import copy
import json
import math

import pytest
import torch
from tensordict import TensorDict
from test_ppo_update import SPEC, _fixed_batch
from tiny_runs import tiny_config
from torch.testing import assert_close

from afst_rl import keys
from afst_rl.actions import ActionConfig
from afst_rl.checkpoint import load_checkpoint
from afst_rl.modules import make_actor, make_value
from afst_rl.objectives import make_estimator
from afst_rl.training.factory import make_env
from afst_rl.training.ppo import (
    PPOConfig,
    PPOLearner,
    explained_variance,
    make_loss,
    monte_carlo_targets,
    update,
    update_keys,
)
from afst_rl.training.train import train


def _sampled_batch(actor):
    """test_ppo_update's fixed batch with actions sampled from the policy (its own are the
    mean), their log-probabilities and a fixed seed."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    batch = _fixed_batch(actor)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        torch.manual_seed(4)
        actor(batch)
    return batch


def _networks(seed: int = 0):
    torch.manual_seed(seed)
    return make_actor(2, SPEC, -0.5, [0.6, 0.0]), make_value(SPEC)


def _spinning_up_policy_update(batch, actor, lr, iters, target_kl, clip=0.2):
    """Spinning Up's ppo.update(), policy half, verbatim in its math: advantages standardised
    over the buffer, then up to ``iters`` full-batch steps, each first computing the loss and
    approx KL and stopping (without the step) once KL > 1.5 target_kl. Returns the iterations
    that stepped."""
    adv = batch["advantage"].squeeze(-1)
    adv = (adv - adv.mean()) / adv.std(unbiased=False)
    logp_old = batch[keys.ACTION_LOG_PROB]
    opt = torch.optim.Adam(actor.parameters(), lr=lr)
    for i in range(iters):
        dist = actor.get_dist(batch.clone(False))
        logp = dist.log_prob(batch[keys.ACTION])
        ratio = torch.exp(logp - logp_old)
        clip_adv = torch.clamp(ratio, 1 - clip, 1 + clip) * adv
        loss_pi = -(torch.min(ratio * adv, clip_adv)).mean()
        kl = (logp_old - logp).mean().item()
        if kl > 1.5 * target_kl:
            return i
        opt.zero_grad()
        loss_pi.backward()
        opt.step()
    return iters


def test_target_kl_stops_where_spinning_up_does_and_leaves_its_parameters():
    cfg = PPOConfig(
        policy_iters=80,
        value_iters=1,
        minibatch_size=0,
        target_kl=0.01,
        advantage_norm="buffer",
        max_grad_norm=None,
        policy_lr=3e-3,  # large steps: the stop comes after a few iterations
    )
    actor, value = _networks()
    batch = _fixed_batch(actor).select(*update_keys(SPEC))
    reference = copy.deepcopy(actor)
    stepped = _spinning_up_policy_update(batch, reference, cfg.policy_lr, 80, cfg.target_kl)
    assert 1 < stepped < 80  # the test means something: the stop triggered mid-way
    loss_module = make_loss(actor, value, cfg)
    policy_opt = torch.optim.Adam(actor.parameters(), lr=cfg.policy_lr)
    value_opt = torch.optim.Adam(value.parameters(), lr=cfg.value_lr)
    out = update(batch, loss_module, policy_opt, value_opt, cfg)
    assert out["policy_iters"] == stepped
    for (name, p), q in zip(actor.named_parameters(), reference.parameters(), strict=True):
        assert_close(p, q, rtol=1e-4, atol=1e-6, msg=lambda m, n=name: f"{n}: {m}")
    # the logged KL is the final policy's over the whole batch, against the behaviour policy
    with torch.no_grad():
        logp = actor.get_dist(batch.clone(False)).log_prob(batch[keys.ACTION])
    kl = float((batch[keys.ACTION_LOG_PROB] - logp).mean())
    assert out["approx_kl"] == pytest.approx(kl, rel=1e-4, abs=1e-7)
    assert 0.0 <= out["clip_fraction"] <= 1.0


def test_target_kl_is_checked_on_the_full_batch_before_each_minibatch_pass():
    """With minibatches the stop is decided before each pass, on the whole batch: the passes
    run while that KL is at most 1.5 x target_kl, and stop at the first check above it."""
    actor, value = _networks()
    batch = _fixed_batch(actor).select(*update_keys(SPEC))
    cfg = PPOConfig(policy_iters=10, value_iters=1, minibatch_size=128, target_kl=1e-2)
    loss_module = make_loss(actor, value, cfg)
    checks = []  # (batch size, approx KL) of every forward without gradients
    real = loss_module.forward

    def spy(td):
        out = real(td)
        if not torch.is_grad_enabled():
            checks.append((td.numel(), float(out["kl_approx"])))
        return out

    loss_module.forward = spy
    opts = [torch.optim.Adam(m.parameters(), lr=3e-3) for m in (actor, value)]
    done = update(batch, loss_module, *opts, cfg)["policy_iters"]
    assert 1 <= done < 10  # it stopped mid-way
    kls = [kl for n, kl in checks[:-1]]  # the last forward is the final diagnostics
    assert all(n == 384 for n, _ in checks) and len(kls) == done + 1
    assert all(kl <= 1.5e-2 for kl in kls[:-1]) and kls[-1] > 1.5e-2
    cfg = PPOConfig(policy_iters=10, value_iters=1, minibatch_size=128)  # no stop
    assert update(batch, make_loss(actor, value, cfg), *opts, cfg)["policy_iters"] == 10


def test_buffer_normalised_advantages_are_the_whole_batch_standardised():
    """advantage_norm=buffer is advantage_norm=none on advantages standardised once over the
    batch by hand (population std, as Spinning Up's mpi_statistics_scalar)."""
    results = []
    for norm in ("buffer", "none"):
        actor, value = _networks()
        batch = _fixed_batch(actor).select(*update_keys(SPEC))
        if norm == "none":
            adv = batch["advantage"]
            mean = adv.sum() / adv.numel()
            std = torch.sqrt(((adv - mean) ** 2).sum() / adv.numel())
            batch["advantage"] = (adv - mean) / std
        cfg = PPOConfig(policy_iters=2, value_iters=1, minibatch_size=128, advantage_norm=norm)
        opts = [torch.optim.Adam(m.parameters(), lr=3e-4) for m in (actor, value)]
        torch.manual_seed(5)
        update(batch, make_loss(actor, value, cfg), *opts, cfg)
        results.append([p.detach().clone() for p in actor.parameters()])
    for p, q in zip(*results, strict=True):
        assert_close(p, q, rtol=1e-5, atol=1e-7)
    # and minibatch normalisation is another update
    actor, value = _networks()
    batch = _fixed_batch(actor).select(*update_keys(SPEC))
    cfg = PPOConfig(policy_iters=2, value_iters=1, minibatch_size=128)
    opts = [torch.optim.Adam(m.parameters(), lr=3e-4) for m in (actor, value)]
    torch.manual_seed(5)
    update(batch, make_loss(actor, value, cfg), *opts, cfg)
    assert any(
        not torch.allclose(p, q) for p, q in zip(actor.parameters(), results[0], strict=True)
    )


def _episode_data():
    """[1, 7] decisions: an arrival at t=2, a timeout (truncation) at t=4, and the batch's end
    at t=6, with durations, rewards and values all different."""
    T = 7
    reward = torch.tensor([1.0, -2.0, 5.0, 0.5, 3.0, -1.0, 2.0])
    duration = torch.tensor([0.4, 1.2, 0.8, 2.0, 0.3, 0.6, 1.5])
    terminated = torch.tensor([0, 0, 1, 0, 0, 0, 0]).bool()
    done = torch.tensor([0, 0, 1, 0, 1, 0, 0]).bool()
    value = torch.tensor([10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0])
    next_value = torch.tensor([20.0, 30.0, 99.0, 50.0, 77.0, 70.0, 88.0])  # 99: ignored
    data = TensorDict(
        {
            keys.STATE_VALUE: value[None, :, None],
            keys.NEXT: {
                keys.REWARD: reward[None, :, None],
                keys.DURATION: duration[None, :, None],
                keys.TERMINATED: terminated[None, :, None],
                keys.DONE: done[None, :, None],
                keys.STATE_VALUE: next_value[None, :, None],
            },
        },
        batch_size=[1, T],
    )
    return data, reward, duration, terminated, done, next_value


def test_mc_value_target_is_the_hand_discounted_return_with_bootstraps_at_cuts():
    gamma = 0.975
    data, reward, duration, terminated, done, next_value = _episode_data()
    egae = make_estimator("egae", None, gamma, 0.95)
    egae(data)
    advantage = data["advantage"].clone()
    monte_carlo_targets(data, make_estimator("egae", None, gamma, 1.0))
    expected, G = [], None
    for t in reversed(range(len(reward))):
        if terminated[t]:
            G = reward[t]
        elif done[t] or t == len(reward) - 1:  # a timeout, or the batch's end: V(s') bootstraps
            G = reward[t] + gamma ** duration[t] * next_value[t]
        else:
            G = reward[t] + gamma ** duration[t] * G
        expected.append(float(G))
    expected.reverse()
    assert_close(data["value_target"].flatten(), torch.tensor(expected), rtol=1e-6, atol=1e-5)
    assert torch.equal(data["advantage"], advantage)  # the advantages stay EGAE's (lambda 0.95)


def test_explained_variance_matches_its_definition():
    target = torch.tensor([1.0, 2.0, 3.0, 4.0])
    assert explained_variance(target, target) == pytest.approx(1.0)
    assert explained_variance(torch.full((4,), 2.5), target) == pytest.approx(0.0, abs=1e-6)
    value = torch.tensor([1.5, 2.0, 2.0, 4.5])
    resid = target - value
    by_hand = 1 - float(((resid - resid.mean()) ** 2).mean()) / 1.25
    assert explained_variance(value, target) == pytest.approx(by_hand)


def test_a_log_std_floor_holds_after_every_step():
    """Advantages that reward actions near the mean push the log-std down; the floor stops it."""
    results = {}
    for floor in (None, -0.55):
        actor, value = _networks()
        batch = _sampled_batch(actor)
        z = (batch[keys.ACTION] - batch[keys.LOC]) / batch[keys.SCALE]
        batch["advantage"] = 1.0 - z.square().sum(-1, keepdim=True)
        batch = batch.select(*update_keys(SPEC))
        cfg = PPOConfig(policy_iters=5, value_iters=1, minibatch_size=64, log_std_floor=floor)
        opts = [torch.optim.Adam(m.parameters(), lr=0.02) for m in (actor, value)]
        update(batch, make_loss(actor, value, cfg), *opts, cfg)
        results[floor] = next(p for n, p in actor.named_parameters() if "scale" in n).detach()
    assert float(results[None].max()) < -0.6  # without the floor it falls past -0.55
    assert torch.equal(results[-0.55], torch.full_like(results[-0.55], -0.55))


def test_critic_loss_l2_is_the_squared_error():
    actor, value = _networks()
    batch = _fixed_batch(actor).select(*update_keys(SPEC))
    loss_module = make_loss(actor, value, PPOConfig(critic_loss="l2"))
    with torch.no_grad():
        v = value(batch.clone(False))[keys.STATE_VALUE]
        got = loss_module.loss_critic(batch.clone(False))[0].mean()
    assert float(got) == pytest.approx(float(((v - batch["value_target"]) ** 2).mean()), rel=1e-5)


def test_every_epoch_logs_the_diagnostics(tmp_path):
    run = tmp_path / "r"
    train(tiny_config(run, target_kl=0.05, value_target="mc", advantage_norm="buffer"))
    scalars = run / "logs" / "train" / "scalars"
    for name in ("approx_kl", "clip_fraction", "explained_variance", "policy_iters", "log_std"):
        rows = (scalars / f"{name}.csv").read_text().splitlines()
        assert len(rows) == 2 and all(math.isfinite(float(r.split(",")[1])) for r in rows)
    for i in range(2):  # one per dimension of the raw action (v, omega)
        assert (scalars / f"log_std_{i}.csv").is_file()
    assert (scalars / "mean_duration.csv").is_file()
    log = load_checkpoint(run / "last.pt")["config"]
    assert (log["target_kl"], log["value_target"], log["advantage_norm"]) == (0.05, "mc", "buffer")


def test_a_stored_config_keeps_its_advantage_normalisation():
    base = tiny_config("x").to_dict()
    del base["advantage_norm"]
    assert PPOConfig.from_dict({**base, "normalize_advantage": False}).advantage_norm == "none"
    assert PPOConfig.from_dict({**base, "normalize_advantage": True}).advantage_norm == "minibatch"
    assert PPOConfig.from_dict(base).advantage_norm == "minibatch"


@pytest.mark.parametrize("tau_tp", [0.2, 0.8])
def test_the_per_decision_penalty_follows_tau_tp(tau_tp):
    """r = 200 progress + 500 arrival - 500 collision - 12 tau - 10 tau_TP (paper Eq. 5), at
    the run's tau_TP: make_env passed the default 0.4 to the reward whatever action.tau_tp was."""
    env = make_env("sparse", num_envs=4, seed=3, action=ActionConfig(tau_tp=tau_tp))
    td = env.reset()
    base = env.base_env
    goal, before = base.goal_world.clone(), base.pose[:, :2].clone()
    td[keys.ACTION] = torch.tensor([[0.3, 0.1], [0.1, -0.5], [0.6, 0.0], [0.05, 0.9]])
    nxt = env.step(td)[keys.NEXT]
    after = nxt[keys.POSE][:, :2]
    progress = torch.linalg.vector_norm(goal - before, dim=-1) - torch.linalg.vector_norm(
        goal - after, dim=-1
    )
    tau = nxt[keys.DURATION].squeeze(-1)
    expected = (
        200 * progress
        + 500 * nxt[keys.ARRIVAL].squeeze(-1).float()
        - 500 * nxt[keys.COLLISION].squeeze(-1).float()
        - 12 * tau
        - 10 * tau_tp
    )
    assert_close(nxt[keys.REWARD].squeeze(-1), expected, rtol=1e-5, atol=1e-3)


def test_a_fork_continues_adams_state_and_a_weights_only_one_says_it_cannot(tmp_path, capsys):
    from afst_rl.checkpoint import save_checkpoint, weights_only

    parent = tmp_path / "parent"
    train(tiny_config(parent))
    saved = load_checkpoint(parent / "last.pt")
    capsys.readouterr()
    fork = PPOLearner(tiny_config(tmp_path / "fork", init_from=str(parent / "last.pt")))
    assert "continues the checkpoint's Adam state" in capsys.readouterr().out
    state = fork.policy_opt.state_dict()["state"]
    for k, v in saved["policy_opt"]["state"].items():
        assert torch.equal(state[k]["exp_avg"], v["exp_avg"])
        assert torch.equal(state[k]["exp_avg_sq"], v["exp_avg_sq"])
    lean = tmp_path / "lean.pt"
    save_checkpoint(lean, {k: v for k, v in weights_only(saved).items() if k != "version"})
    PPOLearner(tiny_config(tmp_path / "fork2", init_from=str(lean)))
    assert "starts a fresh Adam (the checkpoint is weights-only)" in capsys.readouterr().out


def test_the_paper_preset_is_spinning_ups_ppo():
    from afst_rl.training.cli import compose_train, config_from_hydra

    cfg = config_from_hydra(compose_train(["preset=paper"]), "runs/x")
    assert (cfg.policy_iters, cfg.value_iters, cfg.minibatch_size) == (80, 80, 0)
    assert (cfg.target_kl, cfg.critic_loss, cfg.value_target) == (0.01, "l2", "mc")
    assert (cfg.advantage_norm, cfg.max_grad_norm, cfg.entropy_coeff) == ("buffer", None, 0.0)
    assert (cfg.policy_lr, cfg.value_lr, cfg.init_log_std) == (3e-4, 1e-3, -0.5)
    assert (cfg.frames_per_batch, cfg.gamma, cfg.lmbda) == (2000, 0.975, 0.95)
    json.dumps(cfg.to_dict())  # stored as config.json
