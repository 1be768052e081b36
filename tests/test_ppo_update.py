"""The fast PPO update (issue 8) does the same learning math as the loop it replaced.

The reference below is the update loop as it stood before (commit d53b278): ClipPPOLoss with
the critic term computed on every policy minibatch, fed the whole collected TensorDict, and
contiguous (NCHW) networks. One epoch on a fixed batch must leave the same parameters and the
same last gradients in both networks.
"""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch.testing import assert_close
from torchrl.objectives import ClipPPOLoss

from afst_rl import keys
from afst_rl.modules import NetworkSpec, make_actor, make_value
from afst_rl.training.collect import contiguous_copy as _contiguous
from afst_rl.training.ppo import PPOConfig, make_loss, update, update_keys

SPEC = NetworkSpec(channels=(4, 8, 8), hidden=32, goal_hidden=16)


def _fixed_batch(actor, size: int = 384) -> TensorDict:
    gen = torch.Generator().manual_seed(7)
    local_map = torch.randint(0, 4, (size, 1, 48, 48), generator=gen).float() / 3
    td = TensorDict(
        {
            keys.LOCAL_MAP: local_map,
            keys.GOAL: 4 * torch.rand(size, 2, generator=gen) - 2,
            keys.NEXT: {
                keys.LOCAL_MAP: local_map.flip(-1),
                keys.GOAL: torch.rand(size, 2, generator=gen),
                keys.REWARD: torch.randn(size, 1, generator=gen),
                keys.DONE: torch.zeros(size, 1, dtype=torch.bool),
                keys.TERMINATED: torch.zeros(size, 1, dtype=torch.bool),
            },
        },
        batch_size=[size],
    )
    with torch.no_grad():
        torch.manual_seed(3)
        actor(td)  # action, loc, scale and action_log_prob of the behaviour policy
    td["advantage"] = torch.randn(size, 1, generator=gen)
    td["value_target"] = torch.randn(size, 1, generator=gen)
    return td


def _reference_update(flat, actor, value, cfg: PPOConfig):
    """The pre-issue-8 loop, verbatim in its math."""
    loss_module = ClipPPOLoss(
        actor,
        value,
        clip_epsilon=cfg.clip_epsilon,
        entropy_coeff=cfg.entropy_coeff,
        normalize_advantage=cfg.advantage_norm == "minibatch",
        critic_coeff=1.0,
        loss_critic_type="smooth_l1",
    )
    policy_params, value_params = list(actor.parameters()), list(value.parameters())
    policy_opt = torch.optim.Adam(policy_params, lr=cfg.policy_lr)
    value_opt = torch.optim.Adam(value_params, lr=cfg.value_lr)

    def step(opt, loss, params):
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
        opt.step()

    mb = cfg.minibatch_size
    for _ in range(cfg.policy_iters):
        for idx in torch.randperm(flat.numel()).split(mb):
            out = loss_module(flat[idx])
            step(policy_opt, out["loss_objective"] + out.get("loss_entropy", 0.0), policy_params)
    for _ in range(cfg.value_iters):
        for idx in torch.randperm(flat.numel()).split(mb):
            critic = loss_module.loss_critic(flat[idx])
            critic = critic[0] if isinstance(critic, tuple) else critic
            step(value_opt, critic.mean(), value_params)


def test_one_epoch_matches_the_previous_update_loop():
    torch.manual_seed(0)
    cfg = PPOConfig(policy_iters=3, value_iters=3, minibatch_size=128, entropy_coeff=0.01)
    actor, value = make_actor(2, SPEC, -0.5, [0.6, 0.0]), make_value(SPEC)
    batch = _fixed_batch(actor)
    ref_actor, ref_value = _contiguous(actor), _contiguous(value)
    initial = [p.detach().clone() for p in actor.parameters()]

    torch.manual_seed(11)
    _reference_update(batch.clone(), ref_actor, ref_value, cfg)

    loss_module = make_loss(actor, value, cfg)
    policy_opt = torch.optim.Adam(actor.parameters(), lr=cfg.policy_lr)
    value_opt = torch.optim.Adam(value.parameters(), lr=cfg.value_lr)
    torch.manual_seed(11)
    out = update(batch.select(*update_keys(SPEC)), loss_module, policy_opt, value_opt, cfg)

    assert set(out) >= {"policy_loss", "value_loss", "grad_norm", "policy_s", "value_s"}
    for new, ref in ((actor, ref_actor), (value, ref_value)):
        for (name, p), (_, q) in zip(new.named_parameters(), ref.named_parameters(), strict=True):
            assert_close(p, q, rtol=1e-5, atol=1e-6, msg=lambda m, n=name: f"{n}: {m}")
            assert_close(p.grad, q.grad, rtol=1e-4, atol=1e-6, msg=lambda m, n=name: f"{n}: {m}")
    assert any(not torch.equal(p, p0) for p, p0 in zip(actor.parameters(), initial, strict=True))


@pytest.mark.parametrize(
    ("minibatch", "policy_iters", "value_iters", "steps"),
    [(0, 80, 80, (80, 80)), (0, 3, 5, (3, 5)), (128, 2, 1, (6, 3)), (100, 1, 1, (4, 4))],
)
def test_full_batch_and_minibatch_modes_take_the_gradient_steps_they_say(
    minibatch, policy_iters, value_iters, steps
):
    """minibatch_size=0 (the paper's full-batch iterations, 80 + 80 per 2000 decisions): one
    optimiser step per iteration; minibatches of M over B samples: ceil(B / M) per pass. Each
    step of the full batch sees all 384 samples."""
    cfg = PPOConfig(policy_iters=policy_iters, value_iters=value_iters, minibatch_size=minibatch)
    actor, value = make_actor(2, SPEC, -0.5, [0.6, 0.0]), make_value(SPEC)
    batch = _fixed_batch(actor).select(*update_keys(SPEC))
    loss_module = make_loss(actor, value, cfg)
    policy_opt = torch.optim.Adam(actor.parameters(), lr=cfg.policy_lr)
    value_opt = torch.optim.Adam(value.parameters(), lr=cfg.value_lr)
    counted = {"policy": 0, "value": 0}
    sizes: list[int] = []
    for name, opt in (("policy", policy_opt), ("value", value_opt)):
        opt.register_step_post_hook(lambda *_, n=name: counted.__setitem__(n, counted[n] + 1))
    real_forward = loss_module.forward

    def forward(td):
        sizes.append(td.numel())
        return real_forward(td)

    loss_module.forward = forward
    update(batch, loss_module, policy_opt, value_opt, cfg)
    assert (counted["policy"], counted["value"]) == steps
    if minibatch == 0:  # and one more, without gradients: the final policy's diagnostics
        assert sizes == [384] * (policy_iters + 1)
