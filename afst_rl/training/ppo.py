"""AFST training (paper Alg. 1): collect in parallel -> EGAE -> PPO policy / value updates.

Reads top to bottom like CleanRL's ppo_continuous_action.py: config -> networks -> the learn
step (:class:`PPOLearner`) -> the loop. The epoch skeleton shared with SDDQN (collect -> learn ->
log -> validate -> checkpoint) is :func:`afst_rl.training.loop.run_epochs`; the run folder and
bookkeeping are :mod:`afst_rl.training.run`. Library code takes a plain :class:`PPOConfig`; the
Hydra CLI builds it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torchrl.objectives import ClipPPOLoss

from afst_rl import keys
from afst_rl.bounds import (
    BOOL,
    FINITE,
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    PROBABILITY,
    list_of,
    number,
    one_of,
    optional,
    setting,
)
from afst_rl.checkpoint import load_optimizer, load_state
from afst_rl.envs import RewardSpec
from afst_rl.modules import NetworkSpec, make_actor, make_value
from afst_rl.modules.networks import observation_keys
from afst_rl.modules.precision import set_precision
from afst_rl.objectives import ESTIMATORS, make_estimator
from afst_rl.objectives.shaping import add_potential_shaping
from afst_rl.training.collect import batch_stats
from afst_rl.training.loop import run_training
from afst_rl.training.run import TrainConfig, init_checkpoint

# What the clipped objective and the value loss read from the batch, besides the observations
# the networks read (observation_keys of the network spec).
LOSS_KEYS = (keys.ACTION, keys.ACTION_LOG_PROB, "advantage", "value_target")

CRITIC_LOSSES = ("smooth_l1", "l2")  # torchrl's loss_critic_type: Huber (delta 1) | squared
# lambda: the estimator's TD(lambda) return; mc: discounted (gamma^tau) rewards-to-go
VALUE_TARGETS = ("lambda", "mc")
# advantages standardised over each minibatch (torchrl's), the whole batch (Spinning Up's), or not
ADVANTAGE_NORMS = ("minibatch", "buffer", "none")
KL_STOP_FACTOR = 1.5  # Spinning Up: stop the policy iterations once approx KL > 1.5 target_kl


def update_keys(spec: NetworkSpec) -> tuple[str, ...]:
    """The keys the PPO update reads from a batch: the networks' observations and LOSS_KEYS."""
    return (*observation_keys(spec), *LOSS_KEYS)


@dataclass
class PPOConfig(TrainConfig):
    """A PPO run: the shared :class:`TrainConfig` plus the policy, advantage and PPO settings."""

    algorithm: str = "ppo"
    # policy at initialisation
    # raw-action mean at initialisation (None: the action pipeline's initial_loc)
    init_loc: list[float] | None = setting(None, optional(list_of(FINITE)))
    init_log_std: float = setting(-0.5, FINITE)
    # advantage
    estimator: str = setting("egae", one_of(ESTIMATORS))  # egae | td0 | gae
    lmbda: float = setting(0.95, PROBABILITY)
    # PPO
    policy_lr: float = setting(3e-4, POSITIVE)
    value_lr: float = setting(1e-3, POSITIVE)
    policy_iters: int = setting(3, POSITIVE_INT)  # passes over the batch per epoch
    value_iters: int = setting(3, POSITIVE_INT)
    minibatch_size: int = setting(1024, NON_NEGATIVE_INT)  # 0 = full batch
    clip_epsilon: float = setting(0.2, number(0, 1, open_high=True))
    entropy_coeff: float = setting(0.0, NON_NEGATIVE)
    advantage_norm: str = setting("minibatch", one_of(ADVANTAGE_NORMS))
    # stop an epoch's policy passes before the one at which the full-batch approx KL exceeds
    # KL_STOP_FACTOR x target_kl (None: all policy_iters passes run)
    target_kl: float | None = setting(None, optional(POSITIVE))
    critic_loss: str = setting("smooth_l1", one_of(CRITIC_LOSSES))
    value_target: str = setting("lambda", one_of(VALUE_TARGETS))
    # the policy's log-std is kept >= this after every policy step (None: no floor)
    log_std_floor: float | None = setting(None, optional(FINITE))
    # False: a timeout (truncation) ends the return like an arrival or collision, V(s') = 0
    bootstrap_timeouts: bool = setting(True, BOOL)
    # True: the approach reward in its potential-based form epsilon_a (d - gamma^tau d')
    potential_shaping: bool = setting(False, BOOL)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.algorithm != "ppo":
            raise ValueError(
                f"PPOConfig is for algorithm='ppo', got {self.algorithm!r} (SDDQN: DQNConfig)"
            )

    @classmethod
    def from_dict(cls, d: dict):
        """As :meth:`TrainConfig.from_dict`; a config stored before ``advantage_norm`` existed
        keeps its meaning (``normalize_advantage: true`` is "minibatch", false "none")."""
        if "normalize_advantage" in d and "advantage_norm" not in d:
            d = {**d, "advantage_norm": "minibatch" if d["normalize_advantage"] else "none"}
        return super().from_dict(d)


def estimate_advantage(data, value, advantage, bootstrap_timeouts: bool = True) -> None:
    """Write ``state_value``, ``("next", "state_value")``, ``advantage`` and ``value_target``
    into the [N, T] ``data`` in place: V(s) and V(s') by the value network, then the estimator
    (built with ``value_network=None``). ``bootstrap_timeouts=False`` treats a timeout like an
    arrival or collision (no V(s') after it), for the escape evidence."""
    if not bootstrap_timeouts:
        data[keys.NEXT, keys.TERMINATED] = data[keys.NEXT, keys.DONE].clone()
    with torch.no_grad():
        value(data)
        next_state_value(data, value)
        advantage(data)


def next_state_value(data, value) -> None:
    """Write V(s') as ``("next", "state_value")`` of the [N, T] ``data``, reusing V(s).

    Inside a trajectory s'_t is s_{t+1}, so V(s'_t) = V(s_{t+1}) is read from ``state_value``.
    The network runs only where that does not hold: the last column (s' is outside the batch)
    and steps that end an episode (s' is the final observation, s_{t+1} the reset after it).
    """
    fresh = data[keys.NEXT, keys.DONE].squeeze(-1).clone()  # [N, T]
    fresh[:, -1] = True
    state_value = data[keys.STATE_VALUE]
    next_value = torch.empty_like(state_value)
    next_value[:, :-1] = state_value[:, 1:]
    ends = data[keys.NEXT].select(*value.in_keys)[fresh]  # [K], K = N + episode ends
    next_value[fresh] = value(ends)[keys.STATE_VALUE]
    data[keys.NEXT, keys.STATE_VALUE] = next_value


def monte_carlo_targets(data, returns) -> None:
    """Replace ``value_target`` of the [N, T] ``data`` (already advantaged, with V(s) and V(s'))
    by the discounted rewards-to-go, G_t = r_t + gamma^tau_t G_{t+1}: 0 after a terminal step,
    V(s') where a trajectory is cut (a timeout, the batch's end). ``returns`` is the lambda = 1
    estimator of the run's kind; the advantages stay the run's own (Spinning Up's PPO)."""
    advantage = data["advantage"].clone()
    with torch.no_grad():
        returns(data)
    data["advantage"] = advantage


def explained_variance(value: torch.Tensor, target: torch.Tensor) -> float:
    """1 - Var(target - V) / Var(target) over a batch (1: V explains the targets, 0: no better
    than their mean, < 0: worse)."""
    total = target.var(unbiased=False)
    return float(1.0 - (target - value).var(unbiased=False) / total.clamp_min(1e-12))


def build_networks(cfg: PPOConfig):
    """(actor, value): the Gaussian policy and the value network of a config."""
    actor = make_actor(
        cfg.action.dim, cfg.network, cfg.init_log_std, cfg.init_loc or cfg.action.initial_loc()
    )
    value = make_value(cfg.network)
    return actor, value


def log_std_parameter(actor) -> torch.nn.Parameter | None:
    """The Gaussian policy's state-independent log-std [A] (None for an actor without one)."""
    for name, p in actor.named_parameters():
        if "scale" in name:
            return p
    return None


def policy_log_std(actor) -> float:
    """Mean log-std of the Gaussian policy (its state-independent scale parameter)."""
    p = log_std_parameter(actor)
    return math.nan if p is None else float(p.detach().mean())


def _update(optimizer, loss, params, max_norm: float | None) -> float:
    """One step; the gradient's norm (clipped to ``max_norm`` first unless it is None: an
    infinite limit measures the norm and leaves the gradient as it is)."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(params, math.inf if max_norm is None else max_norm)
    optimizer.step()
    return float(norm)


def standardized(advantage: torch.Tensor) -> torch.Tensor:
    """(A - mean) / std over the whole batch, the std of the batch itself (Spinning Up's)."""
    return (advantage - advantage.mean()) / advantage.std(unbiased=False).clamp_min(1e-8)


def make_loss(actor, value, cfg: PPOConfig) -> ClipPPOLoss:
    """The clipped PPO objective over the actor, with the ``cfg.critic_loss`` value loss of
    ``value`` (smooth-L1 or squared error); advantages standardised per minibatch when
    ``cfg.advantage_norm`` is "minibatch" ("buffer" is done once per batch by :func:`update`)."""
    # critic_coeff=0: the policy passes compute only the clipped objective (no critic forward on
    # every policy minibatch); the value passes call loss_critic, the same value loss.
    # functional=False: torchrl's functional parameter copies lose the channels-last layout and
    # made every convolution convert it (measured: update 1.0 s vs 1.45 s per epoch).
    return ClipPPOLoss(
        actor,
        value,
        clip_epsilon=cfg.clip_epsilon,
        entropy_coeff=cfg.entropy_coeff,
        normalize_advantage=cfg.advantage_norm == "minibatch",
        critic_coeff=0.0,
        loss_critic_type=cfg.critic_loss,
        functional=False,  # the modules' own (channels-last) weights, not functional copies
    )


def _minibatches(batch, size: int):
    """One pass over ``batch`` [B]: shuffled minibatches of ``size``, or the batch itself when
    ``size`` covers it (a full-batch step's mean does not depend on the order)."""
    if size >= batch.numel():
        return [batch]
    return [batch[idx] for idx in torch.randperm(batch.numel()).split(size)]


def update(batch, loss_module: ClipPPOLoss, policy_opt, value_opt, cfg: PPOConfig) -> dict:
    """One epoch of PPO updates on a batch that carries advantages and value targets.

    Up to ``cfg.policy_iters`` passes of the clipped objective over shuffled minibatches of
    ``cfg.minibatch_size`` (0: the full batch, one step per pass); with ``cfg.target_kl`` the
    full-batch approx KL of the current policy is checked before each pass, and the passes stop
    once it exceeds 1.5 x target_kl (Spinning Up's early stopping; on a full batch the check
    reuses the pass's own forward). Then ``cfg.value_iters`` passes of the value loss (the two
    networks are separate, so the order changes nothing but the random permutations).

    Args:
        batch: TensorDict [B] with at least :func:`update_keys` of the networks' spec.
        loss_module: ClipPPOLoss over the actor and the value network.
        policy_opt, value_opt: their optimisers.
        cfg: iterations, minibatch size, KL stop, advantage normalisation, gradient clipping
            (``max_grad_norm`` None: none) and the log-std floor.

    Returns:
        the last minibatch's ``policy_loss``, ``value_loss`` and policy ``grad_norm``; the
        policy passes done (``policy_iters``); the final policy's full-batch ``approx_kl`` and
        ``clip_fraction`` against the behaviour policy; the wall time of the two phases
        ``policy_s``, ``value_s`` [s].
    """
    policy_params = [p for g in policy_opt.param_groups for p in g["params"]]
    value_params = [p for g in value_opt.param_groups for p in g["params"]]
    log_std = log_std_parameter(loss_module.actor_network)
    if cfg.advantage_norm == "buffer":
        batch = batch.clone(False)
        batch["advantage"] = standardized(batch["advantage"])
    mb = cfg.minibatch_size or batch.numel()
    full = mb >= batch.numel()
    limit = None if cfg.target_kl is None else KL_STOP_FACTOR * cfg.target_kl
    start = time.perf_counter()
    done, grad_norm, out = 0, math.nan, None
    for _ in range(cfg.policy_iters):
        if limit is not None and not full:
            with torch.no_grad():
                if float(loss_module(batch)["kl_approx"]) > limit:
                    break
        for part in _minibatches(batch, mb):
            out = loss_module(part)
            if limit is not None and full and float(out["kl_approx"]) > limit:
                break
            policy_loss = out["loss_objective"] + out.get("loss_entropy", torch.zeros(()))
            grad_norm = _update(policy_opt, policy_loss, policy_params, cfg.max_grad_norm)
            if cfg.log_std_floor is not None and log_std is not None:
                with torch.no_grad():
                    log_std.clamp_(min=cfg.log_std_floor)
        else:
            done += 1
            continue
        break  # the KL check inside the full-batch pass stopped it
    with torch.no_grad():  # the policy the epoch leaves, against the one that collected
        final = loss_module(batch)
    policy_done = time.perf_counter()
    for _ in range(cfg.value_iters):
        for part in _minibatches(batch, mb):
            critic_loss = loss_module.loss_critic(part)[0].mean()
            _update(value_opt, critic_loss, value_params, cfg.max_grad_norm)
    return {
        "policy_loss": float((final if out is None else out)["loss_objective"].detach()),
        "value_loss": float(critic_loss.detach()),
        "grad_norm": grad_norm,
        "policy_iters": done,
        "approx_kl": float(final["kl_approx"]),
        "clip_fraction": float(final["clip_fraction"]),
        "policy_s": policy_done - start,
        "value_s": time.perf_counter() - policy_done,
    }


class PPOLearner:
    """PPO's part of the epoch (:class:`~afst_rl.training.loop.Learner`): the Gaussian actor
    (which also collects) and the value network, their optimisers, EGAE and the PPO update."""

    def __init__(self, cfg: PPOConfig) -> None:
        self.cfg = cfg
        self.actor, self.value = build_networks(cfg)
        set_precision(self.actor, cfg.precision)  # the collection policy too: it is this actor
        set_precision(self.value, cfg.precision)
        self.loss_module = make_loss(self.actor, self.value, cfg)
        # The estimator reads V(s) and V(s') that the loop writes with one plain call each.
        self.advantage = make_estimator(cfg.estimator, None, cfg.gamma, cfg.lmbda)
        # value_target=mc: the lambda = 1 return of the same kind (gamma^tau unless plain GAE)
        self.returns = (
            make_estimator("gae" if cfg.estimator == "gae" else "egae", None, cfg.gamma, 1.0)
            if cfg.value_target == "mc"
            else None
        )
        self.policy_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.policy_lr)
        self.value_opt = torch.optim.Adam(self.value.parameters(), lr=cfg.value_lr)
        if cfg.init_from and not cfg.resume:  # fine-tuning: the weights and Adam's state
            start = init_checkpoint(cfg)
            load_state(self.actor, start["policy"], "policy", cfg.init_from)
            load_state(self.value, start["value"], "value", cfg.init_from)
            self.fork_optimizers(start)
        self.acting = self.policy = self.actor

    def fork_optimizers(self, start: dict) -> None:
        """A fork continues Adam's moments where its checkpoint holds them: a fresh Adam's
        first steps are its largest (bias-corrected moments of one gradient), and a first
        epoch from a low-sigma checkpoint then moves the policy far (approx KL 5-13). A
        weights-only checkpoint has none: the fork starts a fresh Adam, and says so."""
        cfg = self.cfg
        if "policy_opt" in start and "value_opt" in start:
            load_optimizer(self.policy_opt, start["policy_opt"], cfg.policy_lr)
            load_optimizer(self.value_opt, start["value_opt"], cfg.value_lr)
            how = "continues the checkpoint's Adam state"
        else:
            how = "starts a fresh Adam (the checkpoint is weights-only)"
        print(f"afst-train: init_from={cfg.init_from}: the fork {how}", flush=True)

    def load(self, ckpt: dict) -> None:
        cfg = self.cfg
        load_state(self.actor, ckpt["policy"], "policy", cfg.resume)
        load_state(self.value, ckpt["value"], "value", cfg.resume)
        load_optimizer(self.policy_opt, ckpt["policy_opt"], cfg.policy_lr)
        load_optimizer(self.value_opt, ckpt["value_opt"], cfg.value_lr)
        torch.manual_seed(cfg.seed + ckpt["counters"]["epoch"])

    def state(self) -> dict:
        return {
            "policy": self.actor.state_dict(),
            "value": self.value.state_dict(),
            "policy_opt": self.policy_opt.state_dict(),
            "value_opt": self.value_opt.state_dict(),
        }

    def learn(self, data) -> dict:
        cfg = self.cfg
        start = time.perf_counter()
        stats = batch_stats(data)
        if cfg.potential_shaping:
            add_potential_shaping(data, cfg.gamma, RewardSpec.approach)
        data[keys.NEXT, keys.REWARD] = data[keys.NEXT, keys.REWARD] * cfg.reward_scale
        # EGAE over [envs, time]: the collector returns [N, T] (workers stacked on dim 0).
        data = data.reshape(-1, cfg.frames_per_batch // (cfg.num_envs * cfg.workers))
        estimate_advantage(data, self.value, self.advantage, cfg.bootstrap_timeouts)
        if self.returns is not None:
            monte_carlo_targets(data, self.returns)
        # V(s) at collection against the targets it is fitted to next
        explained = explained_variance(data[keys.STATE_VALUE], data["value_target"])
        # Only what the losses read is indexed per minibatch (not the next observations).
        batch = data.reshape(-1).select(*update_keys(cfg.network))
        advantaged = time.perf_counter()
        losses = update(batch, self.loss_module, self.policy_opt, self.value_opt, cfg)
        log_std = log_std_parameter(self.actor)
        per_dim = {} if log_std is None else {
            f"log_std_{i}": float(x) for i, x in enumerate(log_std.detach())
        }  # fmt: skip
        return {
            **stats,
            **losses,
            "explained_variance": explained,
            "log_std": policy_log_std(self.actor),
            **per_dim,
            "advantage_s": advantaged - start,
        }

    def postfix(self, metrics: dict) -> dict:
        return {
            "sr": f"{metrics.get('success_rate', float('nan')):.2f}",
            "d": f"{metrics['mean_duration']:.2f}",
            "dps": f"{metrics['decisions_per_s']:.0f}",
        }


def train_ppo(cfg: PPOConfig, on_epoch: Callable[[dict], None] | None = None) -> dict:
    """Train and return the final metrics. Writes config.json, checkpoints and logs to run_dir.

    Args:
        cfg: the run's settings.
        on_epoch: called with each epoch's metrics (losses, batch outcomes, and the time split
            ``collect_s``, ``advantage_s``, ``policy_s``, ``value_s`` [s]) before validation.
    """
    return run_training(cfg, PPOLearner, on_epoch)
