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
from afst_rl.bounds import (
    BOOL,
    NON_NEGATIVE_INT,
    POSITIVE_INT,
    integer,
    list_of,
    optional,
    setting,
)

GOAL_FRAMES = integer(1, 3, what="an integer from 1 to 3 (the env stacks 3 goal frames)")


@dataclass(frozen=True)
class NetworkSpec:
    """Architecture of both networks (saved in checkpoints and checked on load).

    The defaults are today's CPU network; ``conf/network/`` holds the presets (``small``, the
    default, ``mid`` and ``authors``: the img_env / DDRL4NAV layout, conv 3 x 3 stride 1 with
    64 / 128 / 256 channels, each followed by a 2 x 2 max-pool, FC 9216 -> 512, two 512 hidden layers).

    Args:
        channels: conv channels. Defaults to (8, 16, 16) (sized for CPU training).
        hidden: width of the fused hidden layer(s). Defaults to 128.
        goal_hidden: width of the goal MLP; 0 feeds the goal features straight into the fused
            layer. Defaults to 64.
        map_size: local map cells per side. Defaults to 48.
        trail: also read the ``trail`` observation (two breadcrumbs of the driven path, a memory
            of where the robot came from; not in the paper). Defaults to False.
        kernels: conv kernel sizes, one per layer; None: 5 for the first layer, 3 after.
        stride: conv stride of every layer. Defaults to 2.
        pool: max-pool size after each conv + ReLU (1 = no pooling). Defaults to 1.
        map_hidden: width of an FC + ReLU layer over the flattened CNN output (0 = none).
            Defaults to 0.
        hidden_layers: fused hidden layers (each ``hidden`` wide, ReLU). Defaults to 1.
        goal_frames: decisions of goal state the network reads: 1 = the current goal only;
            2 or 3 also read the ``goal_history`` observation's previous (x, y, yaw) frames
            (the authors' state vector stacks 3, zero-padded at an episode's start). Defaults
            to 1.
    """

    # the bounds a training config checks (afst_rl.bounds); 0 = none for the *_hidden widths
    channels: tuple[int, ...] = setting((8, 16, 16), list_of(POSITIVE_INT))
    hidden: int = setting(128, POSITIVE_INT)
    goal_hidden: int = setting(64, NON_NEGATIVE_INT)
    map_size: int = setting(48, POSITIVE_INT)
    trail: bool = setting(False, BOOL)
    kernels: tuple[int, ...] | None = setting(None, optional(list_of(POSITIVE_INT)))
    stride: int = setting(2, POSITIVE_INT)
    pool: int = setting(1, POSITIVE_INT)
    map_hidden: int = setting(0, NON_NEGATIVE_INT)
    hidden_layers: int = setting(1, POSITIVE_INT)
    goal_frames: int = setting(1, GOAL_FRAMES)

    def layer_kernels(self) -> tuple[int, ...]:
        """The kernel size of each conv layer."""
        if self.kernels is not None:
            return tuple(self.kernels)
        return tuple(5 if i == 0 else 3 for i in range(len(self.channels)))

    def cnn_output_size(self) -> int:
        """Cells per side of the last conv (or pool) output: ``map_size`` shrunk by the strides
        (``(s + 1) // stride`` per layer with padding k // 2) and pools (``s // pool``)."""
        size = self.map_size
        for k in self.layer_kernels():
            size = (size + 2 * (k // 2) - k) // self.stride + 1
            size //= self.pool
        return size

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        if self.kernels is not None:
            d["kernels"] = list(self.kernels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> NetworkSpec:
        """The spec of a dict (lists as tuples); values are checked by the training config."""
        d = dict(d)
        for key in ("channels", "kernels"):
            if isinstance(d.get(key), list):
                d[key] = tuple(d[key])
        return cls(**d)


def observation_keys(spec: NetworkSpec | None = None) -> list[str]:
    """The observation keys a network of ``spec`` reads, in its forward's argument order."""
    spec = spec or NetworkSpec()
    return (
        [keys.LOCAL_MAP, keys.GOAL]
        + ([keys.TRAIL] if spec.trail else [])
        + ([keys.GOAL_HISTORY] if spec.goal_frames > 1 else [])
    )


def history_features(goal_history: torch.Tensor, frames: int) -> torch.Tensor:
    """[B, 3, 3] goal history (newest first) -> [B, 3 (frames - 1)]: the previous ``frames - 1``
    frames' (x/5, y/5, yaw/pi); zeros where the episode had not begun."""
    previous = goal_history[:, 1:frames]
    scale = previous.new_tensor([5.0, 5.0, torch.pi])
    return (previous / scale).reshape(goal_history.shape[0], -1)


def goal_features(goal: torch.Tensor) -> torch.Tensor:
    """[..., 2] goal in the robot frame [m] -> [..., 5] (x/5, y/5, log(1 + dist), cos, sin of bearing)."""
    dist = torch.linalg.vector_norm(goal, dim=-1, keepdim=True)
    unit = goal / dist.clamp_min(1e-6)
    return torch.cat([goal / 5.0, torch.log1p(dist), unit], dim=-1)


class NavigationNet(nn.Module):
    """(local_map [B, 1, S, S], goal [B, 2][, trail [B, 4]]) -> [B, out_dim] float32.

    Conv layers (today's: kernel 5/3/3, stride 2 each, ReLU; see :class:`NetworkSpec`) over the
    local map, an MLP over goal features, concatenated into ReLU hidden layer(s) and a linear
    head. The CNN runs in channels-last memory format (weights and activations): the same
    function, but oneDNN's small-channel convolutions are about twice as fast that way on CPU
    (afst-bench --train).

    Precision: ``precision = "bf16"`` (:func:`afst_rl.modules.precision.set_precision`) runs
    everything up to the head under ``torch.autocast("cpu", torch.bfloat16)`` (oneDNN's AMX /
    AVX-512 BF16 kernels); the head is a float32 linear layer over the float32-cast hidden
    features, so the output (action mean, value, Q) is float32 and not rounded to bf16.
    ``precision = "fp64"`` (evaluation) runs every layer on float64 inputs and weights and
    rounds the output to float32: the same output whichever CPU kernels ran. The
    weights (the optimiser's master copy) stay float32 either way. The attribute is not part of
    the state dict: a network built from a checkpoint runs in float32 unless asked.
    """

    precision: str = "fp32"

    def __init__(self, out_dim: int, spec: NetworkSpec | None = None) -> None:
        super().__init__()
        spec = spec or NetworkSpec()
        layers, c_in = [], 1
        for c, k in zip(spec.channels, spec.layer_kernels(), strict=True):
            layers += [nn.Conv2d(c_in, c, k, stride=spec.stride, padding=k // 2)]
            layers += [nn.ReLU(inplace=True)]
            if spec.pool > 1:
                layers += [nn.MaxPool2d(spec.pool)]
            c_in = c
        size = spec.cnn_output_size()
        map_features = c_in * size * size
        if spec.map_hidden:
            layers += [nn.Flatten(), nn.Linear(map_features, spec.map_hidden), nn.ReLU()]
            map_features = spec.map_hidden
        else:
            layers += [nn.Flatten()]
        self.cnn = nn.Sequential(*layers).to(memory_format=torch.channels_last)
        self.trail = spec.trail
        self.goal_frames = spec.goal_frames
        self.extra_keys = observation_keys(spec)[2:]  # what forward's *extra are
        goal_in = 5 + 4 * spec.trail + 3 * (spec.goal_frames - 1)
        if spec.goal_hidden:
            self.goal_mlp = nn.Sequential(nn.Linear(goal_in, spec.goal_hidden), nn.ReLU())
        else:
            self.goal_mlp = nn.Identity()
        fused = [nn.Linear(map_features + (spec.goal_hidden or goal_in), spec.hidden), nn.ReLU()]
        for _ in range(spec.hidden_layers - 1):
            fused += [nn.Linear(spec.hidden, spec.hidden), nn.ReLU()]
        self.fuse = nn.Sequential(*fused)
        self.head = nn.Linear(spec.hidden, out_dim)

    def forward(
        self, local_map: torch.Tensor, goal: torch.Tensor, *extra: torch.Tensor
    ) -> torch.Tensor:
        """``extra``: the ``trail`` [B, 4] (network.trail) and then the ``goal_history``
        [B, 3, 3] (network.goal_frames > 1) observations, in :func:`observation_keys` order
        (a network that reads neither ignores one passed, as before goal_frames)."""
        batch = local_map.shape[:-3]
        exact = self.precision == "fp64"
        if exact:
            local_map, goal = local_map.double(), goal.double()
            extra = tuple(e.double() for e in extra)
        m = local_map.reshape(-1, *local_map.shape[-3:]).contiguous(
            memory_format=torch.channels_last
        )
        g = goal_features(goal.reshape(-1, 2))
        wanted = self.extra_keys
        if len(extra) < len(wanted):
            raise ValueError(
                f"this network also reads the observations {wanted} (network.trail / "
                f"network.goal_frames), got {len(extra)} of them"
            )
        extras = dict(zip(wanted, extra))  # noqa: B905 - one it does not read is ignored
        if self.trail:
            g = torch.cat([g, extras[keys.TRAIL].reshape(-1, 4) / 5.0], dim=-1)
        if self.goal_frames > 1:
            history = extras[keys.GOAL_HISTORY].reshape(-1, 3, 3)
            g = torch.cat([g, history_features(history, self.goal_frames)], dim=-1)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.precision == "bf16"):
            z = torch.cat([self.cnn(m), self.goal_mlp(g)], dim=-1)
            h = self.fuse(z)
        return self.head(h if exact else h.float()).float().reshape(*batch, -1)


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
