"""bf16 mixed precision (issue 22): the same learning as fp32 on a recorded batch, the autocast
region around the networks only, float32 everywhere else, and the precision of a run stored,
resumed and not imposed on evaluation."""

from __future__ import annotations

import json

import pytest
import torch
from tiny_runs import TINY_ARGS, tiny_config
from torchrl.envs.utils import ExplorationType, set_exploration_type

from afst_rl import keys
from afst_rl.modules import NetworkSpec, make_actor, make_value
from afst_rl.modules import precision as precision_mod
from afst_rl.modules.networks import NavigationNet
from afst_rl.modules.precision import module_precision, resolve_precision, set_precision
from afst_rl.objectives import make_estimator
from afst_rl.training.factory import ActionConfig, make_env
from afst_rl.training.ppo import PPOConfig, estimate_advantage, make_loss, update_keys

pytestmark = pytest.mark.skipif(
    not precision_mod.bf16_supported(), reason="this CPU has no native bf16 kernels"
)
NET = NetworkSpec()  # today's network: the one whose numerics matter


@pytest.fixture(scope="module")
def recorded():
    """(actor, value, batch): today's networks, slightly trained away from their initial head
    (so every layer carries gradient), and a [512] batch recorded on sparse by the fp32 actor,
    with EGAE advantages and value targets."""
    torch.manual_seed(0)
    action = ActionConfig()
    actor = make_actor(action.dim, NET, init_loc=action.initial_loc())
    value = make_value(NET)
    with torch.no_grad():  # a head of the size training gives it, not the 0.01 initial scale
        for net in (actor, value):
            head = next(m for m in net.modules() if isinstance(m, NavigationNet)).head
            head.weight.normal_(0.0, 0.05)
    env = make_env("sparse", num_envs=64, seed=5, action=action)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        data = env.rollout(8, actor, break_when_any_done=False)  # [64, 8]
    advantage = make_estimator("egae", None, 0.975, 0.95)
    data[keys.NEXT, keys.REWARD] = data[keys.NEXT, keys.REWARD] * 0.01
    estimate_advantage(data, value, advantage)
    return actor, value, data.reshape(-1).select(*update_keys(NET))


def _grads(loss_fn, module) -> dict[str, torch.Tensor]:
    module.zero_grad(set_to_none=True)
    loss_fn().backward()
    return {n: p.grad.clone() for n, p in module.named_parameters() if p.grad is not None}


def test_bf16_gradients_match_fp32_per_parameter_tensor(recorded):
    actor, value, batch = recorded
    cfg = PPOConfig(num_envs=64, frames_per_batch=512)
    loss = make_loss(actor, value, cfg)
    cases = {
        "policy": (actor, lambda: loss(batch)["loss_objective"]),
        "value": (value, lambda: loss.loss_critic(batch)[0].mean()),
    }
    for what, (module, fn) in cases.items():
        grads = {}
        for precision in ("fp32", "bf16"):
            set_precision(actor, precision)
            set_precision(value, precision)
            grads[precision] = _grads(fn, module)
        set_precision(actor, "fp32")
        set_precision(value, "fp32")
        assert grads["fp32"].keys() == grads["bf16"].keys() and len(grads["fp32"]) >= 8
        for name, g32 in grads["fp32"].items():
            cos = torch.nn.functional.cosine_similarity(
                g32.flatten(), grads["bf16"][name].flatten(), dim=0
            )
            assert g32.abs().sum() > 0, (what, name)
            assert cos >= 0.99, f"{what} {name}: cosine {float(cos):.4f}"


def test_ppo_ratio_of_an_unchanged_bf16_policy_is_one(recorded):
    """Collected in bf16 at 64 robots a step, re-evaluated in bf16 as one 512-sample batch (the
    loss's minibatch): the ratio exp(log pi - log pi_old) stays within 1e-3 of 1."""
    actor, _, _ = recorded
    env = make_env("sparse", num_envs=64, seed=6)
    set_precision(actor, "bf16")
    try:
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            data = env.rollout(8, actor, break_when_any_done=False).reshape(-1)
            dist = actor.get_dist(data.select(keys.LOCAL_MAP, keys.GOAL))
            log_prob = dist.log_prob(data[keys.ACTION])
    finally:
        set_precision(actor, "fp32")
    assert log_prob.dtype == data[keys.ACTION_LOG_PROB].dtype == torch.float32
    ratio = torch.exp(log_prob - data[keys.ACTION_LOG_PROB])
    assert (ratio - 1).abs().max() <= 1e-3, float((ratio - 1).abs().max())


def test_bf16_mean_actions_match_fp32_before_and_after_the_tp_transform(recorded):
    actor, _, batch = recorded
    transform = ActionConfig().transform()
    raw = {}
    for precision in ("fp32", "bf16"):
        set_precision(actor, precision)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            raw[precision] = actor(batch.select(keys.LOCAL_MAP, keys.GOAL).clone())[keys.ACTION]
    set_precision(actor, "fp32")
    assert not torch.equal(raw["fp32"], raw["bf16"])  # bf16 did run
    # raw actions are O(1): stated tolerance 0.01 absolute
    torch.testing.assert_close(raw["bf16"], raw["fp32"], atol=1e-2, rtol=0)
    v32, v16 = transform.to_base(raw["fp32"]), transform.to_base(raw["bf16"])
    # (v [m/s], omega [rad/s], d [s]) within 0.02 of each other
    torch.testing.assert_close(v16, v32, atol=2e-2, rtol=0)


def test_autocast_covers_the_networks_only(recorded):
    actor, value, batch = recorded
    seen: list[tuple[str, bool, torch.dtype]] = []

    def hook(name):
        def record(module, inputs, output):
            seen.append((name, torch.is_autocast_enabled("cpu"), output.dtype))

        return record

    nets = [m for m in (*actor.modules(), *value.modules()) if isinstance(m, NavigationNet)]
    handles = []
    for net in nets:
        handles.append(net.cnn[0].register_forward_hook(hook("conv")))
        handles.append(net.fuse[0].register_forward_hook(hook("fuse")))
        handles.append(net.head.register_forward_hook(hook("head")))
    set_precision(actor, "bf16")
    set_precision(value, "bf16")
    try:
        cfg = PPOConfig(num_envs=64, frames_per_batch=512)
        out = make_loss(actor, value, cfg)(batch)
        critic = make_loss(actor, value, cfg).loss_critic(batch)[0]
        with torch.no_grad():
            state_value = value(batch.select(keys.LOCAL_MAP, keys.GOAL))[keys.STATE_VALUE]
    finally:
        for h in handles:
            h.remove()
        set_precision(actor, "fp32")
        set_precision(value, "fp32")
    assert {(n, on, dt) for n, on, dt in seen} == {
        ("conv", True, torch.bfloat16),
        ("fuse", True, torch.bfloat16),
        ("head", False, torch.float32),
    }
    assert not torch.is_autocast_enabled("cpu")
    for name in ("loss_objective", "clip_fraction", "kl_approx"):
        if name in out.keys():
            assert out[name].dtype == torch.float32, name
    assert critic.dtype == state_value.dtype == torch.float32
    assert batch["advantage"].dtype == batch["value_target"].dtype == torch.float32
    # master weights stay float32
    assert {p.dtype for p in (*actor.parameters(), *value.parameters())} == {torch.float32}


def test_egae_and_optimiser_state_stay_fp32_in_a_bf16_run(tmp_path):
    from afst_rl.checkpoint import load_checkpoint
    from afst_rl.training.ppo import train_ppo

    rows: list[dict] = []
    train_ppo(tiny_config(tmp_path / "run", precision="bf16"), on_epoch=rows.append)
    ckpt = load_checkpoint(tmp_path / "run" / "last.pt")
    states = [
        t
        for opt in ("policy_opt", "value_opt")
        for s in ckpt[opt]["state"].values()
        for t in s.values()
        if torch.is_tensor(t) and t.is_floating_point()
    ]
    assert states and {t.dtype for t in states} == {torch.float32}
    assert {t.dtype for t in ckpt["policy"].values()} == {torch.float32}
    assert all(torch.isfinite(torch.tensor(r["policy_loss"])) for r in rows)


# ------------------------------------------------------------------ stored, resumed, evaluated
def test_bf16_checkpoint_evaluates_in_fp32_unless_asked_and_survives_a_resume(tmp_path, cli):
    from afst_rl.evaluation.policies import load_learned

    run = tmp_path / "bf"
    rc, _, err = cli(*TINY_ARGS, "total_frames=64", "precision=bf16", f"hydra.run.dir={run}")
    assert rc == 0, err
    assert "precision bf16" in err
    assert json.loads((run / "config.json").read_text())["precision"] == "bf16"
    assert module_precision(load_learned(run / "last.pt").policy) == "fp32"
    assert module_precision(load_learned(run / "last.pt", precision="bf16").policy) == "bf16"

    rc, out, err = cli(f"resume={run / 'last.pt'}", "total_frames=128")
    assert rc == 0, err
    assert "precision bf16" in err  # the resumed run trains in bf16 again
    saved = json.loads((run / "config.json").read_text())
    assert saved["precision"] == "bf16" and saved["total_frames"] == 128

    rc, out, err = cli(f"resume={run / 'last.pt'}", "total_frames=192", "precision=fp32")
    assert rc == 0, err
    assert "precision: 'bf16' -> 'fp32'" in out and "precision bf16" not in err


def test_eval_cli_runs_a_checkpoint_in_the_precision_asked(tmp_path, monkeypatch):
    from afst_rl.evaluation import cli as eval_cli
    from afst_rl.training.ppo import train_ppo

    train_ppo(tiny_config(tmp_path / "run"))
    used = []
    from afst_rl.evaluation import policies  # evaluate_method imports make_policy from here

    original = policies.make_policy

    def spy(*args, **kwargs):
        loaded = original(*args, **kwargs)
        used.append(module_precision(loaded.policy))
        return loaded

    monkeypatch.setattr(policies, "make_policy", spy)
    for precision in ("fp32", "bf16"):
        cfg = eval_cli.compose_eval(
            [
                f"checkpoint={tmp_path / 'run' / 'last.pt'}",
                "scenarios=[sparse]",
                "episodes=4",
                "num_envs=4",
                "figures=0",
                f"output_dir={tmp_path / 'eval'}",
                f"precision={precision}",
            ]
        )
        eval_cli.evaluate_method(cfg)
    assert used == ["fp32", "bf16"]


def test_bad_precision_is_refused_naming_the_key(tmp_path, cli):
    with pytest.raises(ValueError, match="precision must be one of"):
        tiny_config(tmp_path, precision="fp16")
    rc, _, err = cli(*TINY_ARGS, "precision=half", f"hydra.run.dir={tmp_path / 'r'}")
    assert rc == 2 and "precision must be one of ('fp32', 'bf16'), got 'half'" in err
    assert not (tmp_path / "r" / "config.json").exists()
    # fp64 is evaluation's: training refuses it by name (an optimiser needs float32 weights)
    rc, _, err = cli(*TINY_ARGS, "precision=fp64", f"hydra.run.dir={tmp_path / 'r'}")
    assert rc == 2 and "precision must be one of ('fp32', 'bf16'), got 'fp64'" in err


def test_bf16_falls_back_to_fp32_with_one_line_on_a_cpu_without_it(monkeypatch, capsys):
    monkeypatch.setattr(precision_mod, "bf16_supported", lambda: False)
    assert resolve_precision("bf16", who="afst-train") == "fp32"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "running in fp32" in err[0] and err[0].startswith("afst-train:")
    assert resolve_precision("fp32") == "fp32"
    assert capsys.readouterr().err == ""


def test_sddqn_trains_in_bf16(tmp_path):
    from tiny_runs import tiny_dqn_config

    from afst_rl.training.dqn import train_dqn

    cfg = tiny_dqn_config(tmp_path / "q", precision="bf16")
    result = train_dqn(cfg)
    assert result["frames"] == 256 and torch.isfinite(torch.tensor(result["loss"]))


# --------------------------------------------------------------------------- network presets
@pytest.mark.parametrize(
    ("preset", "cnn_features"), [("small", 576), ("mid", 2304), ("authors", 512)]
)
def test_network_presets_build_run_and_are_checked_from_a_checkpoint(
    tmp_path, preset, cnn_features
):
    from afst_rl.checkpoint import CheckpointError
    from afst_rl.training.bench import bench_config
    from afst_rl.training.ppo import train_ppo

    cfg = bench_config([f"network={preset}"])
    net = NavigationNet(2, cfg.network)
    maps, goals = torch.rand(3, 1, 48, 48), torch.randn(3, 2)
    assert net.cnn(maps).shape == (3, cnn_features)
    for precision in ("fp32", "bf16"):
        set_precision(net, precision)
        assert net(maps, goals).shape == (3, 2)
    if preset == "authors":  # 9216 -> 512 after three 2 x 2 pools of 256 channels (48 -> 6)
        assert net.cnn[-2].in_features == 256 * 6 * 6 and len(net.fuse) == 4
        return  # too big to train in a unit test
    small = tiny_config(tmp_path / "a", network=cfg.network, total_frames=64)
    train_ppo(small)
    other = "mid" if preset == "small" else "small"
    resumed = tiny_config(
        tmp_path / "b",
        network=bench_config([f"network={other}"]).network,
        resume=str(tmp_path / "a" / "last.pt"),
    )
    from afst_rl.training.run import resume_checkpoint

    with pytest.raises(CheckpointError, match="network"):
        resume_checkpoint(resumed)
