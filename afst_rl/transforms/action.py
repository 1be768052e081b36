"""Policy-action -> base-action (v, omega, d) transforms (paper Sec. III-C, IV-A, Eq. 1-2).

Each is a TorchRL ``Transform`` acting in the inverse direction: the policy writes its raw action
under ``"action"``; ``TransformedEnv`` maps a clone to the env's 3-D (v, omega, d), so the
collected data keeps the raw action whose log-probability PPO uses.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform

ACTIVATIONS = ("elu", "relu")


def modified_elu(v_raw: torch.Tensor) -> torch.Tensor:
    """Eq. 2: ``0.2 exp(5 v_raw - 1)`` below 0.2, identity above (continuous and C1 at 0.2)."""
    return torch.where(v_raw < 0.2, 0.2 * torch.exp(5.0 * v_raw.clamp(max=0.2) - 1.0), v_raw)


def tp_to_base(
    raw: torch.Tensor,
    tau_tp: float = 0.4,
    max_lin_vel: float = 0.6,
    max_ang_vel: float = 0.9,
    activation: str = "elu",
) -> torch.Tensor:
    """Raw 2-D action -> TP virtual action -> executable (v, omega, d) (Eq. 1-2).

    ``k = max(v_TP / v_m, |omega_TP| / omega_m)``, ``v = v_TP / k``, ``omega = omega_TP / k``,
    ``d = k tau_TP``: the robot drives the TP arc at the largest speed its limits allow, so one
    of |v| = v_m, |omega| = omega_m holds (unless the TP action is zero: then v = omega = d = 0).

    Args:
        raw: [..., 2] (v_raw, omega_raw). tau_tp: TP time scale [s].
        max_lin_vel: v_m [m/s]. max_ang_vel: omega_m [rad/s].
        activation: "elu" (Eq. 2) or "relu" (the -ELU ablation).

    Returns:
        [..., 3] (v [m/s], omega [rad/s], d [s]).
    """
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
    v_raw, w_tp = raw[..., 0], raw[..., 1]
    v_tp = modified_elu(v_raw) if activation == "elu" else torch.relu(v_raw)
    k = torch.maximum(v_tp / max_lin_vel, w_tp.abs() / max_ang_vel)
    safe_k = k.clamp_min(1e-8)
    return torch.stack([v_tp / safe_k, w_tp / safe_k, k * tau_tp], dim=-1)


class PolicyAction(Transform):
    """Base: maps a ``dim``-D policy action to the env's 3-D (v, omega, d) on the way in.

    ``raw`` names the policy action's entries for error messages.
    """

    dim = 2
    raw = "(v_raw, ω_raw)"

    def __init__(self, action_key: str = "action") -> None:
        super().__init__(
            in_keys=[], out_keys=[], in_keys_inv=[action_key], out_keys_inv=[action_key]
        )

    def to_base(self, action: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def _inv_apply_transform(self, action: torch.Tensor) -> torch.Tensor:
        batch = tuple(self.parent.batch_size) if self.parent is not None else None
        expected = (*batch, self.dim) if batch is not None else None
        if action.shape[-1] != self.dim or (expected is not None and action.shape != expected):
            shape = f"({', '.join(map(str, expected))})" if expected else f"(..., {self.dim})"
            raise ValueError(
                f"behind {type(self).__name__} an action is the policy's raw {self.raw} per "
                f"robot, shape {shape}, which it turns into the env's (v, ω, d); got shape "
                f"{tuple(action.shape)}"
            )
        if not torch.isfinite(action).all():
            raise ValueError(
                f"{type(self).__name__}: policy action contains NaN or inf; check the policy output"
            )
        return self.to_base(action)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        input_spec = input_spec.clone()
        key = ("full_action_spec", self.in_keys_inv[0])
        base = input_spec[key]
        input_spec[key] = self.policy_spec(tuple(base.shape[:-1]), base.device, base.dtype)
        return input_spec

    def policy_spec(self, batch_shape: tuple, device, dtype):
        """Spec of the policy-side action: unbounded raw values by default."""
        return Unbounded(shape=(*batch_shape, self.dim), device=device, dtype=dtype)


class TPSpaceAction(PolicyAction):
    """AFST action: raw 2-D -> modified ELU -> TP virtual action -> (v, omega, d) (Eq. 1-2).

    Args:
        tau_tp: TP time scale [s]. Defaults to 0.4.
        max_lin_vel: v_m [m/s]. Defaults to 0.6. max_ang_vel: omega_m [rad/s]. Defaults to 0.9.
        activation: "elu" (paper) or "relu" (-ELU ablation). Defaults to "elu".
    """

    def __init__(
        self,
        tau_tp: float = 0.4,
        max_lin_vel: float = 0.6,
        max_ang_vel: float = 0.9,
        activation: str = "elu",
        action_key: str = "action",
    ) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
        if not tau_tp > 0:
            raise ValueError(f"tau_tp must be > 0 s, got {tau_tp}")
        super().__init__(action_key)
        self.tau_tp, self.max_lin_vel, self.max_ang_vel, self.activation = (
            tau_tp,
            max_lin_vel,
            max_ang_vel,
            activation,
        )

    def to_base(self, action: torch.Tensor) -> torch.Tensor:
        return tp_to_base(action, self.tau_tp, self.max_lin_vel, self.max_ang_vel, self.activation)


def squash_velocities(
    action: torch.Tensor, max_lin_vel: float, max_ang_vel: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Raw [..., >=2] -> (v = v_m sigmoid(raw_0), omega = omega_m tanh(raw_1)) inside the limits."""
    return max_lin_vel * torch.sigmoid(action[..., 0]), max_ang_vel * torch.tanh(action[..., 1])


class FixedDuration(PolicyAction):
    """CAMDRL action: raw (v, omega) squashed into the limits, driven for a fixed ``duration``.

    ``v = v_m sigmoid(v_raw)``, ``omega = omega_m tanh(omega_raw)``, ``d = duration``.

    Args:
        duration: action duration [s]. Defaults to 0.4 (CAMDRL).
    """

    def __init__(
        self,
        duration: float = 0.4,
        max_lin_vel: float = 0.6,
        max_ang_vel: float = 0.9,
        action_key: str = "action",
    ) -> None:
        if not duration > 0:
            raise ValueError(f"duration must be > 0 s, got {duration}")
        super().__init__(action_key)
        self.duration, self.max_lin_vel, self.max_ang_vel = duration, max_lin_vel, max_ang_vel

    def to_base(self, action: torch.Tensor) -> torch.Tensor:
        v, w = squash_velocities(action, self.max_lin_vel, self.max_ang_vel)
        return torch.stack([v, w, torch.full_like(v, self.duration)], dim=-1)


class Direct3D(PolicyAction):
    """-2D-to-3D ablation: the policy outputs (v, omega, d) directly, squashed into the limits.

    ``v = v_m sigmoid``, ``omega = omega_m tanh``, ``d = d_min + (d_max - d_min) sigmoid``.

    Args:
        min_duration, max_duration: duration range [s]. Defaults to 0.1 and 2.0.
    """

    dim = 3
    raw = "(v_raw, ω_raw, d_raw)"

    def __init__(
        self,
        min_duration: float = 0.1,
        max_duration: float = 2.0,
        max_lin_vel: float = 0.6,
        max_ang_vel: float = 0.9,
        action_key: str = "action",
    ) -> None:
        if not 0 <= min_duration < max_duration:
            raise ValueError(
                f"need 0 <= min_duration < max_duration, got {min_duration}, {max_duration}"
            )
        super().__init__(action_key)
        self.min_duration, self.max_duration = min_duration, max_duration
        self.max_lin_vel, self.max_ang_vel = max_lin_vel, max_ang_vel

    def to_base(self, action: torch.Tensor) -> torch.Tensor:
        v, w = squash_velocities(action, self.max_lin_vel, self.max_ang_vel)
        d = self.min_duration + (self.max_duration - self.min_duration) * torch.sigmoid(
            action[..., 2]
        )
        return torch.stack([v, w, d], dim=-1)
