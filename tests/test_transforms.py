"""Policy-action transforms: Eq. 1-2 (modified ELU, TP-space 2-D -> 3-D) written out by hand,
and the transforms inside a TransformedEnv (specs, what the base env receives, what data keeps)."""

from __future__ import annotations

import math
import random

import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from afst_rl import keys
from afst_rl.envs import NavigationEnv
from afst_rl.transforms import Direct3D, FixedDuration, TPSpaceAction
from afst_rl.transforms.action import modified_elu, tp_to_base

V_M, W_M, TAU_TP = 0.6, 0.9, 0.4


# ------------------------------------------------------------------ Eq. 1-2 by hand (scalars)
def elu_by_hand(v_raw: float) -> float:
    """Eq. 2."""
    return 0.2 * math.exp(5.0 * v_raw - 1.0) if v_raw < 0.2 else v_raw


def to_base_by_hand(v_raw, w_raw, tau_tp=TAU_TP, v_m=V_M, w_m=W_M, activation="elu"):
    """Eq. 2 then Eq. 1: (v_raw, omega_raw) -> (v, omega, d)."""
    v_tp = elu_by_hand(v_raw) if activation == "elu" else max(v_raw, 0.0)
    w_tp = w_raw
    k = max(v_tp / v_m, abs(w_tp) / w_m)
    return v_tp / k, w_tp / k, k * tau_tp


def sampled_raw(n: int, seed: int = 0) -> list[tuple[float, float]]:
    rng = random.Random(seed)
    pts = [(rng.uniform(-1.5, 2.5), rng.uniform(-3.0, 3.0)) for _ in range(n)]
    # hand-picked corners: below/at/above the ELU knee, pure rotation, pure translation
    pts += [(0.2, 0.0), (0.19999, 0.0), (-1.0, 0.0), (0.6, 0.0), (3.0, 0.1), (0.0, -0.9)]
    pts += [(0.1, 5.0), (1.2, -1.8), (-0.5, 0.3), (0.25, 0.375)]
    return pts


def test_modified_elu_matches_eq2():
    xs = [x / 50.0 for x in range(-150, 150)] + [0.2, 0.2 - 1e-6, 0.2 + 1e-6]
    got = modified_elu(torch.tensor(xs, dtype=torch.float64)).tolist()
    for x, g in zip(xs, got, strict=True):
        assert g == pytest.approx(elu_by_hand(x), rel=1e-12, abs=1e-15), x


def test_modified_elu_continuous_and_smooth_at_knee():
    eps = 1e-6
    x = torch.tensor([0.2 - eps, 0.2, 0.2 + eps], dtype=torch.float64, requires_grad=True)
    y = modified_elu(x)
    assert y[0].item() == pytest.approx(0.2, abs=1e-5)
    assert y[1].item() == pytest.approx(0.2, abs=1e-12)
    assert y[2].item() == pytest.approx(0.2, abs=1e-5)
    (grad,) = torch.autograd.grad(y.sum(), x)
    # d/dx 0.2 exp(5x - 1) = exp(5x - 1) = 1 at x = 0.2: C1 at the knee
    assert grad.tolist() == pytest.approx([1.0, 1.0, 1.0], abs=1e-4)
    # strictly positive, monotone, finite gradient below the knee (no dead zone as with ReLU)
    xs = torch.linspace(-3.0, 0.2, 200, dtype=torch.float64, requires_grad=True)
    ys = modified_elu(xs)
    assert (ys > 0).all() and (ys.diff() > 0).all()
    (g,) = torch.autograd.grad(ys.sum(), xs)
    assert torch.isfinite(g).all() and (g > 0).all()


@pytest.mark.parametrize("activation", ["elu", "relu"])
def test_tp_to_base_matches_eq1(activation):
    pts = [p for p in sampled_raw(300) if activation == "elu" or p[0] > 0 or p[1] != 0]
    raw = torch.tensor(pts, dtype=torch.float64)
    out = tp_to_base(raw, TAU_TP, V_M, W_M, activation)
    assert out.shape == (len(pts), 3)
    for (vr, wr), (v, w, d) in zip(pts, out.tolist(), strict=True):
        ev, ew, ed = to_base_by_hand(vr, wr, activation=activation)
        assert (v, w, d) == pytest.approx((ev, ew, ed), rel=1e-9, abs=1e-12), (vr, wr)
        # limits hold and one of them saturates: the TP arc at the largest admissible speed
        assert 0.0 <= v <= V_M + 1e-12 and abs(w) <= W_M + 1e-12
        assert math.isclose(v, V_M, rel_tol=1e-9) or math.isclose(abs(w), W_M, rel_tol=1e-9)
        # same path as the TP action driven for tau_TP: v d = v_TP tau_TP, omega d = omega_TP tau_TP
        v_tp = elu_by_hand(vr) if activation == "elu" else max(vr, 0.0)
        assert v * d == pytest.approx(v_tp * TAU_TP, rel=1e-9, abs=1e-12)
        assert w * d == pytest.approx(wr * TAU_TP, rel=1e-9, abs=1e-12)


def test_tp_to_base_float32_and_batch_shape():
    pts = sampled_raw(50, seed=1)
    raw = torch.tensor(pts, dtype=torch.float32).reshape(2, -1, 2)
    out = tp_to_base(raw)
    assert out.shape == (*raw.shape[:-1], 3) and out.dtype == torch.float32
    for (vr, wr), row in zip(pts, out.reshape(-1, 3).tolist(), strict=True):
        assert row == pytest.approx(to_base_by_hand(vr, wr), rel=1e-5, abs=1e-6)


def test_tp_to_base_custom_limits_and_tau():
    vr, wr = 0.9, 0.45
    out = tp_to_base(torch.tensor([[vr, wr]], dtype=torch.float64), 0.25, 1.2, 0.5)
    assert out[0].tolist() == pytest.approx(to_base_by_hand(vr, wr, 0.25, 1.2, 0.5), rel=1e-12)


def test_relu_variant():
    raw = torch.tensor([[-0.5, 0.45], [-2.0, -0.9], [0.1, 0.0], [-1.0, 0.0]], dtype=torch.float64)
    out = tp_to_base(raw, activation="relu")
    # v_raw <= 0: pure rotation at omega_m for |omega_TP| / omega_m * tau_TP
    assert out[0].tolist() == pytest.approx([0.0, W_M, 0.45 / W_M * TAU_TP])
    assert out[1].tolist() == pytest.approx([0.0, -W_M, TAU_TP])
    # v_raw = 0.1 (below the ELU knee): ReLU keeps it, the ELU lifts it to 0.2 e^-0.5
    assert out[2].tolist() == pytest.approx([V_M, 0.0, 0.1 / V_M * TAU_TP])
    elu = tp_to_base(raw[2:3])
    assert elu[0, 2].item() == pytest.approx(elu_by_hand(0.1) / V_M * TAU_TP)
    assert elu[0, 2].item() > out[2, 2].item()
    # zero TP action: the robot stands still for zero time (no division by zero)
    assert out[3].tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="activation"):
        tp_to_base(raw, activation="tanh")


def test_constructor_validation():
    with pytest.raises(ValueError, match="activation"):
        TPSpaceAction(activation="softplus")
    with pytest.raises(ValueError, match="tau_tp"):
        TPSpaceAction(tau_tp=0.0)
    with pytest.raises(ValueError, match="duration"):
        FixedDuration(duration=-0.1)
    with pytest.raises(ValueError, match="min_duration"):
        Direct3D(min_duration=2.0, max_duration=1.0)


# ------------------------------------------------------------------ inside a TransformedEnv
def tp_env(num_envs: int = 4, seed: int = 0, transform=None) -> TransformedEnv:
    return TransformedEnv(
        NavigationEnv("sparse", num_envs=num_envs, seed=seed), transform or TPSpaceAction()
    )


def clip_by_hand(v, w, d, max_duration=4.0):
    return min(max(v, 0.0), V_M), min(max(w, -W_M), W_M), min(max(d, 0.0), max_duration)


def record_commands(env) -> list[torch.Tensor]:
    """The (v, omega, d) [N, 3] commands the base env executes, one per step (Mode1: its
    clipped action), recorded by wrapping its clip_action."""
    base, commands = env.base_env, []
    clip = base.clip_action

    def recording(action):
        commands.append(clip(action))
        return commands[-1]

    base.clip_action = recording
    return commands


def test_tp_env_specs_and_base_command():
    env = tp_env(4)
    assert env.action_spec.shape == (4, 2)
    assert env.base_env.action_spec.shape == (4, 3)
    td = env.reset()
    # the last row has d = 12 * 0.4 s > max_duration: the base env clips it to 4 s
    raw = torch.tensor([[0.1, 0.5], [0.8, -0.1], [-1.0, 2.0], [0.3, -10.8]])
    td[keys.ACTION] = raw.clone()
    commands = record_commands(env)
    out = env.step(td)
    assert torch.equal(out[keys.ACTION], raw)  # the data keeps the raw 2-D action
    cmd = commands[-1]
    assert cmd.shape == (4, 3)
    for (vr, wr), row in zip(raw.tolist(), cmd.tolist(), strict=True):
        expected = clip_by_hand(*to_base_by_hand(vr, wr))
        assert row == pytest.approx(expected, rel=1e-5, abs=1e-6)
    assert cmd[3, 2].item() == pytest.approx(4.0)


def test_tp_env_rollout_keeps_raw_action():
    env = tp_env(3)
    gen = torch.Generator().manual_seed(0)
    sent = []

    def policy(td):
        a = torch.randn(3, 2, generator=gen)
        sent.append(a.clone())
        return td.set(keys.ACTION, a)

    commands = record_commands(env)
    data = env.rollout(5, policy, break_when_any_done=False)
    assert data.batch_size == (3, 5)
    assert data[keys.ACTION].shape == (3, 5, 2)
    assert torch.equal(data[keys.ACTION], torch.stack(sent, dim=1))
    # the last executed command is the transform of the last raw action (clipped)
    assert len(commands) == 5
    for (vr, wr), row in zip(sent[-1].tolist(), commands[-1].tolist(), strict=True):
        assert row == pytest.approx(clip_by_hand(*to_base_by_hand(vr, wr)), rel=1e-5, abs=1e-6)


def test_tp_env_collector_keeps_raw_action():
    env = tp_env(2)
    policy = TensorDictModule(
        lambda goal: torch.cat([0.3 + 0.1 * goal[..., :1], 0.2 * goal[..., 1:]], dim=-1),
        in_keys=[keys.GOAL],
        out_keys=[keys.ACTION],
    )
    collector = Collector(
        env, policy, frames_per_batch=8, total_frames=8, auto_register_policy_transforms=False
    )
    try:
        (data,) = list(collector)
    finally:
        collector.shutdown()
    assert data.numel() == 8
    assert data[keys.ACTION].shape[-1] == 2
    goal = data[keys.GOAL]
    expected = torch.cat([0.3 + 0.1 * goal[..., :1], 0.2 * goal[..., 1:]], dim=-1)
    torch.testing.assert_close(data[keys.ACTION], expected)
    assert (data[keys.NEXT, keys.DURATION] > 0).any()


@pytest.mark.parametrize(
    "transform, dim",
    [
        (TPSpaceAction(), 2),
        (TPSpaceAction(activation="relu"), 2),
        (FixedDuration(), 2),
        (Direct3D(), 3),
    ],
    ids=["tp", "tp-relu", "fixed", "direct3d"],
)
def test_check_env_specs(transform, dim):
    env = tp_env(3, transform=transform)
    assert env.action_spec.shape == (3, dim)
    check_env_specs(env, seed=0)
    data = env.rollout(3, break_when_any_done=False)  # random actions from the (2-D/3-D) spec
    assert data[keys.ACTION].shape == (3, 3, dim)


def test_fixed_duration():
    t = FixedDuration()
    raw = torch.tensor([[-5.0, -5.0], [0.0, 0.0], [5.0, 5.0], [0.3, -0.7]])
    out = t.to_base(raw)
    assert out[:, 2].tolist() == pytest.approx([0.4] * 4)
    assert ((out[:, 0] >= 0) & (out[:, 0] <= V_M)).all()
    assert (out[:, 1].abs() <= W_M).all()
    for (vr, wr), (v, w, _) in zip(raw.tolist(), out.tolist(), strict=True):
        assert v == pytest.approx(V_M / (1 + math.exp(-vr)), rel=1e-5)
        assert w == pytest.approx(W_M * math.tanh(wr), rel=1e-5, abs=1e-7)
    env = tp_env(4, transform=FixedDuration(duration=0.4))
    td = env.reset()
    td[keys.ACTION] = raw
    commands = record_commands(env)
    env.step(td)
    assert commands[-1][:, 2].tolist() == pytest.approx([0.4] * 4)


def test_direct3d_ranges():
    t = Direct3D(min_duration=0.1, max_duration=2.0)
    gen = torch.Generator().manual_seed(1)
    raw = torch.randn(500, 3, generator=gen) * 3
    out = t.to_base(raw)
    v, w, d = out.unbind(-1)
    assert ((v >= 0) & (v <= V_M)).all()
    assert (w.abs() <= W_M).all()
    assert ((d >= 0.1) & (d <= 2.0)).all()
    # extremes reach the ends of the ranges; zero is the middle; monotone in each raw input
    ext = t.to_base(torch.tensor([[-30.0, -30.0, -30.0], [0.0, 0.0, 0.0], [30.0, 30.0, 30.0]]))
    assert ext[0].tolist() == pytest.approx([0.0, -W_M, 0.1], abs=1e-6)
    assert ext[1].tolist() == pytest.approx([V_M / 2, 0.0, 1.05], abs=1e-6)
    assert ext[2].tolist() == pytest.approx([V_M, W_M, 2.0], abs=1e-6)
    line = torch.linspace(-4, 4, 50).unsqueeze(-1).expand(50, 3)
    assert (t.to_base(line).diff(dim=0) > 0).all()


def test_nan_raw_action_raises():
    env = tp_env(2)
    td = env.reset()
    td[keys.ACTION] = torch.tensor([[0.5, 0.0], [float("nan"), 0.1]])
    with pytest.raises(ValueError, match="NaN"):
        env.step(td)
    td[keys.ACTION] = torch.tensor([[0.5, float("inf")], [0.5, 0.1]])
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(td)
    for t in (TPSpaceAction(), FixedDuration()):
        with pytest.raises(ValueError, match="NaN"):
            t.inv(td.set(keys.ACTION, torch.tensor([[float("nan"), 0.0], [0.1, 0.1]])))


def test_wrong_action_dim_raises():
    env = tp_env(2)
    td = env.reset()
    td[keys.ACTION] = torch.zeros(2, 3)  # a 3-D action into the 2-D TP transform
    with pytest.raises(ValueError, match=r"raw \(v_raw, ω_raw\) per robot, shape \(2, 2\)"):
        env.step(td)
