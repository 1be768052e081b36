"""Policy and value networks (paper Sec. IV-B, Fig. 2): local-map CNN + goal MLP.

Both networks share one architecture; the policy head outputs the mean of a Gaussian on the raw
action with a state-independent log-std, the value head a scalar without noise or activation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator

from afst_rl import keys


@dataclass(frozen=True)
class NetworkSpec:
    """Architecture of both networks (saved in checkpoints and checked on load).

    Args:
        channels: conv channels. Defaults to (8, 16, 16) (sized for CPU training).
        hidden: width of the fused hidden layer. Defaults to 128.
        goal_hidden: width of the goal MLP. Defaults to 64.
        map_size: local map cells per side. Defaults to 48.
        trail: also read the ``trail`` observation (two breadcrumbs of the driven path, a memory
            of where the robot came from; not in the paper). Defaults to False.
    """

    channels: tuple[int, ...] = (8, 16, 16)
    hidden: int = 128
    goal_hidden: int = 64
    map_size: int = 48
    trail: bool = False

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> NetworkSpec:
        d = dict(d)
        d["channels"] = tuple(d["channels"])
        return cls(**d)


def observation_keys(spec: NetworkSpec | None = None) -> list[str]:
    """The observation keys a network of ``spec`` reads, in its forward's argument order."""
    return [keys.LOCAL_MAP, keys.GOAL] + ([keys.TRAIL] if spec is not None and spec.trail else [])


def goal_features(goal: torch.Tensor) -> torch.Tensor:
    """[..., 2] goal in the robot frame [m] -> [..., 5] (x/5, y/5, log(1 + dist), cos, sin of bearing)."""
    dist = torch.linalg.vector_norm(goal, dim=-1, keepdim=True)
    unit = goal / dist.clamp_min(1e-6)
    return torch.cat([goal / 5.0, torch.log1p(dist), unit], dim=-1)


class NavigationNet(nn.Module):
    """(local_map [B, 1, S, S], goal [B, 2][, trail [B, 4]]) -> [B, out_dim].

    Conv layers (kernel 5/3/3, stride 2 each, ReLU) over the local map, an MLP over goal features,
    concatenated into a ReLU hidden layer and a linear head. The CNN runs in channels-last memory
    format (weights and activations): the same function, but oneDNN's small-channel convolutions
    are about twice as fast that way on CPU (afst-bench --train).
    """

    def __init__(self, out_dim: int, spec: NetworkSpec | None = None) -> None:
        super().__init__()
        spec = spec or NetworkSpec()
        layers, c_in, size = [], 1, spec.map_size
        for i, c in enumerate(spec.channels):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2), nn.ReLU(inplace=True)]
            c_in, size = c, (size + 1) // 2
        self.cnn = nn.Sequential(*layers, nn.Flatten()).to(memory_format=torch.channels_last)
        self.trail = spec.trail
        self.goal_mlp = nn.Sequential(nn.Linear(5 + 4 * spec.trail, spec.goal_hidden), nn.ReLU())
        self.fuse = nn.Sequential(
            nn.Linear(c_in * size * size + spec.goal_hidden, spec.hidden), nn.ReLU()
        )
        self.head = nn.Linear(spec.hidden, out_dim)

    def forward(
        self, local_map: torch.Tensor, goal: torch.Tensor, trail: torch.Tensor | None = None
    ) -> torch.Tensor:
        batch = local_map.shape[:-3]
        m = local_map.reshape(-1, *local_map.shape[-3:]).contiguous(
            memory_format=torch.channels_last
        )
        g = goal_features(goal.reshape(-1, 2))
        if self.trail:
            if trail is None:
                raise ValueError("this network reads the 'trail' observation (network.trail)")
            g = torch.cat([g, trail.reshape(-1, 4) / 5.0], dim=-1)
        z = torch.cat([self.cnn(m), self.goal_mlp(g)], dim=-1)
        return self.head(self.fuse(z)).reshape(*batch, -1)


def make_actor(
    action_dim: int,
    spec: NetworkSpec | None = None,
    init_log_std: float = -0.5,
    init_loc: list[float] | None = None,
) -> ProbabilisticActor:
    """Gaussian actor on the raw action: loc from a NavigationNet, log-std a free parameter.

    Args:
        action_dim: raw action size (2 for TP-space and CAMDRL, 3 for -2D-to-3D).
        init_log_std: initial log-std of every action dimension. Defaults to -0.5.
        init_loc: initial bias of the mean head (e.g. a forward-driving raw action).
    """
    net = NavigationNet(action_dim, spec)
    with torch.no_grad():
        net.head.weight.mul_(0.01)
        net.head.bias.zero_()
        if init_loc is not None:
            net.head.bias.copy_(torch.as_tensor(init_loc, dtype=torch.float32))
    module = TensorDictModule(
        _WithScale(net, AddStateIndependentNormalScale(action_dim, init_value=init_log_std)),
        in_keys=observation_keys(spec),
        out_keys=[keys.LOC, keys.SCALE],
    )
    return ProbabilisticActor(
        module,
        in_keys=[keys.LOC, keys.SCALE],
        out_keys=[keys.ACTION],
        distribution_class=IndependentNormal,
        return_log_prob=True,
        log_prob_key=keys.ACTION_LOG_PROB,
    )


class _WithScale(nn.Module):
    def __init__(self, net: nn.Module, scale: nn.Module) -> None:
        super().__init__()
        self.net, self.scale = net, scale

    def forward(self, *observation: torch.Tensor):
        return self.scale(self.net(*observation))


def make_value(spec: NetworkSpec | None = None) -> ValueOperator:
    """State-value network V(s) of the same architecture, writing ``state_value``."""
    return ValueOperator(
        NavigationNet(1, spec), in_keys=observation_keys(spec), out_keys=[keys.STATE_VALUE]
    )
