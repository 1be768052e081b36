"""SDDQN: discrete action table, semi-Markov double-DQN target, and the training entry point."""

import itertools
import math

import pytest
import torch
from tensordict import TensorDict
from torch.nn.functional import smooth_l1_loss

from afst_rl import keys
from afst_rl.baselines.sddqn import DiscreteTripleAction, action_table, make_qnet, make_sddqn_loss
from afst_rl.modules import NetworkSpec

SPEC = NetworkSpec(channels=(4, 4, 4), hidden=16, goal_hidden=8)


def test_action_table_is_the_papers_grid():
    table = action_table()
    expected = list(itertools.product((0.0, 0.3, 0.6), (-0.9, 0.0, 0.9), (0.4, 0.8, 1.2, 1.6, 2.0)))
    assert table.shape == (45, 3)
    assert torch.allclose(table, torch.tensor(expected))


def test_discrete_transform_maps_one_hot_to_triple():
    t = DiscreteTripleAction()
    one_hot = torch.nn.functional.one_hot(torch.tensor([0, 17, 44]), 45).float()
    assert torch.equal(t.to_base(one_hot), action_table()[[0, 17, 44]])
    with pytest.raises(ValueError, match="one-hot"):
        t.to_base(torch.zeros(2, 3))


def _batch(b=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    a = torch.randint(45, (b,), generator=g)
    return TensorDict(
        {
            keys.LOCAL_MAP: torch.rand(b, 1, 48, 48, generator=g),
            keys.GOAL: torch.randn(b, 2, generator=g),
            keys.ACTION: torch.nn.functional.one_hot(a, 45).float(),
            keys.NEXT: {
                keys.LOCAL_MAP: torch.rand(b, 1, 48, 48, generator=g),
                keys.GOAL: torch.randn(b, 2, generator=g),
                keys.REWARD: torch.randn(b, 1, generator=g),
                keys.DONE: torch.rand(b, 1, generator=g) < 0.3,
                keys.DURATION: 0.4 + 1.6 * torch.rand(b, 1, generator=g),
            },
        },
        [b],
    ), a


def _q(qnet, params, obs):
    with params.to_module(qnet):
        return qnet(obs.clone())["action_value"]


def test_target_uses_gamma_power_tau_and_online_argmax():
    torch.manual_seed(0)
    qnet = make_qnet(SPEC)
    gamma = 0.9
    loss_module = make_sddqn_loss(qnet, gamma=gamma)
    # make the target network differ from the online one, so the two argmaxes disagree
    with torch.no_grad():
        for p in loss_module.target_value_network_params.values(True, True):
            p.add_(0.5 * torch.randn_like(p))
    td, a = _batch()
    td[keys.NEXT, keys.TERMINATED] = td[keys.NEXT, keys.DONE].clone()
    online, target = (
        loss_module.value_network_params.data,
        loss_module.target_value_network_params.data,
    )
    obs = td.select(keys.LOCAL_MAP, keys.GOAL)
    nxt = td[keys.NEXT].select(keys.LOCAL_MAP, keys.GOAL)
    with torch.no_grad():
        q = _q(qnet, online, obs)[torch.arange(16), a]
        q_next_online = _q(qnet, online, nxt)
        q_next_target = _q(qnet, target, nxt)
    best_online = q_next_online.argmax(-1)
    best_target = q_next_target.argmax(-1)
    assert (best_online != best_target).any(), "test setup: target and online argmax must differ"
    r = td[keys.NEXT, keys.REWARD].squeeze(-1)
    tau = td[keys.NEXT, keys.DURATION].squeeze(-1)
    alive = (~td[keys.NEXT, keys.TERMINATED]).squeeze(-1).float()
    y_double = r + gamma**tau * q_next_target[torch.arange(16), best_online] * alive
    y_wrong = r + gamma**tau * q_next_target[torch.arange(16), best_target] * alive
    y_mdp = r + gamma * q_next_target[torch.arange(16), best_online] * alive
    loss = loss_module(td)["loss"].detach()
    assert loss.item() == pytest.approx(smooth_l1_loss(q, y_double).item(), rel=1e-5)
    assert loss.item() != pytest.approx(smooth_l1_loss(q, y_wrong).item(), rel=1e-3)
    assert loss.item() != pytest.approx(smooth_l1_loss(q, y_mdp).item(), rel=1e-3)


def test_sddqn_trains_through_the_cli(tmp_path):
    from afst_rl.training.cli import main

    code = main(
        [
            "method=sddqn",
            "num_envs=8",
            "frames_per_batch=64",
            "total_frames=256",
            "batch_size=16",
            "updates_per_batch=2",
            "eval_every=2",
            "eval_episodes=2",
            "progress=false",
            f"hydra.run.dir={tmp_path}",
        ]
    )
    assert code == 0
    ckpt = torch.load(tmp_path / "last.pt", weights_only=True)
    assert ckpt["counters"]["frames"] == 256
    assert ckpt["config"]["method"] == "sddqn"
    # it learned: a finite loss from the first batch on (the buffer holds 4 x 16 = 64 after
    # one epoch), and Adam has taken 4 epochs x 2 updates steps (its own step count)
    losses = [float(x.split(",")[1]) for x in (tmp_path / "logs/train/scalars/loss.csv").open()]
    assert len(losses) == 4 and all(math.isfinite(x) for x in losses)
    steps = {int(v["step"]) for v in ckpt["q_opt"]["state"].values()}
    assert steps == {8}
    from afst_rl.evaluation.policies import make_policy

    loaded = make_policy("sddqn", str(tmp_path / "last.pt"))
    assert loaded.action.kind == "discrete"


def test_sddqn_resume_restores_the_target_network_and_the_optimizer(tmp_path, cli):
    """One resumed batch that is too small to train on (the replay buffer starts empty, and
    updates wait for 4 x batch_size transitions) leaves the Q and target networks and the
    optimizer exactly as checkpointed. The target differs from the Q network after the soft
    updates, so a resume that copied the Q weights into it would fail here."""
    args = [
        "method=sddqn",
        "num_envs=8",
        "frames_per_batch=64",
        "batch_size=32",  # updates start at 128 transitions
        "updates_per_batch=2",
        "eval_every=1000",
        "progress=false",
        f"hydra.run.dir={tmp_path}",
    ]
    rc, _, err = cli(*args, "total_frames=256")
    assert rc == 0, err
    before = torch.load(tmp_path / "last.pt", weights_only=True)
    target, online = before["q_target"], before["policy"]
    assert set(target) == set(online)
    assert any(not torch.equal(target[k], online[k]) for k in target)  # soft updates moved it
    rc, out, err = cli(f"resume={tmp_path / 'last.pt'}", "total_frames=320")
    assert rc == 0, err
    assert "resuming" in out
    after = torch.load(tmp_path / "last.pt", weights_only=True)
    assert after["counters"]["frames"] == 320
    for k in target:
        assert torch.equal(after["q_target"][k], target[k]), k
        assert torch.equal(after["policy"][k], online[k]), k
    state_before, state_after = before["q_opt"]["state"], after["q_opt"]["state"]
    assert state_after.keys() == state_before.keys() and len(state_before) == len(online)
    for i, moments in state_before.items():
        for name, value in moments.items():  # step, exp_avg, exp_avg_sq
            assert torch.equal(state_after[i][name], value), (i, name)

    # a target network with entries missing is refused, not resumed with random weights there
    del after["q_target"][next(iter(after["q_target"]))]
    torch.save(after, tmp_path / "last.pt")
    rc, _, err = cli(f"resume={tmp_path / 'last.pt'}", "total_frames=384")
    assert rc != 0 and "target network's entries differ from its Q network's" in err, err


@pytest.mark.parametrize(
    "args, key",
    [
        (["replay_size=100", "batch_size=64"], "replay_size=100 is below 4 x batch_size = 256"),
        (["total_frames=128", "batch_size=64"], "total_frames=128 is below 4 x batch_size = 256"),
    ],
)
def test_settings_that_would_never_update_are_refused_by_name(tmp_path, cli, args, key):
    """A run whose replay buffer (or whole budget) is smaller than the transitions collected
    before the first update would train to the end without one gradient step."""
    rc, _, err = cli("method=sddqn", *args, f"hydra.run.dir={tmp_path / 'r'}")
    assert rc == 2 and key in err and "no gradient step would ever run" in err
    assert not (tmp_path / "r" / "config.json").exists()
