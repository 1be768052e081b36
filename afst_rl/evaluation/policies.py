"""Policies for evaluation: learned checkpoints (AFST, CAMDRL, ablations) and the baselines.

A policy here is a pair (policy, action): ``policy`` writes ``"action"`` into a TensorDict and
``action`` is the ActionConfig of the transform the env needs (None when the policy emits the
base action (v, omega, d) itself, as DWA does).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from afst_rl.checkpoint import CheckpointError, load_checkpoint, load_state
from afst_rl.training.factory import ActionConfig

LEARNED = ("afst", "camdrl", "sddqn", "go_dwa", "afst-elu", "afst-egae", "afst-smdp", "afst-tp")
METHODS = LEARNED + ("dwa",)


def policy_name(method: str, ablation: str = "none") -> str:
    """The name a trained policy goes by in afst-eval (``method=``) and its tables: the method,
    or ``method-ablation`` for an ablation (``afst-elu``)."""
    return method if ablation == "none" else f"{method}-{ablation}"


@dataclass
class LoadedPolicy:
    """A policy with what the env needs to run it: the one thing every way of running a
    checkpoint starts from (:func:`load_learned`; DWA through :func:`make_policy`)."""

    policy: object
    action: ActionConfig | None
    name: str
    config: dict

    def base_actions(self):
        """A callable mapping an observation TensorDict to base actions (v, omega, d) [N, 3]
        with the deterministic policy mean (for figures and demos on a plain NavigationEnv)."""
        if self.action is None:
            raise ValueError(f"'{self.name}' emits base actions itself; run its policy directly")
        transform = self.action.transform()

        def act(td: TensorDictBase) -> torch.Tensor:
            with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
                raw = self.policy(td.clone(False))["action"]
            return transform.to_base(raw)

        return act


def load_learned(
    path: str | Path, expect_method: str | None = None, precision: str = "fp32"
) -> LoadedPolicy:
    """Rebuild the acting network of a checkpoint (PPO actor or SDDQN Q network) from the config
    stored inside. It runs in ``precision`` ("fp32" or "bf16"), whatever the run trained in."""
    from afst_rl.modules.precision import set_precision
    from afst_rl.training.train import build_policy, config_from_dict

    ckpt = load_checkpoint(path)
    cfg = config_from_dict(ckpt["config"])
    method = policy_name(cfg.method, cfg.ablation)
    if expect_method is not None and expect_method != method:
        raise CheckpointError(
            f"checkpoint '{path}' holds a '{method}' policy, not '{expect_method}'; pass the matching method= or checkpoint="
        )
    actor = set_precision(build_policy(cfg), precision)
    load_state(actor, ckpt["policy"], "policy", path)
    actor.eval()
    return LoadedPolicy(actor, cfg.action, method, ckpt["config"])


def make_policy(
    method: str, checkpoint: str | None = None, precision: str = "fp32", **baseline_kwargs
) -> LoadedPolicy:
    """Policy for ``afst-eval method=...``; learned methods need a checkpoint and run their
    network in ``precision`` (DWA has none)."""
    if method not in METHODS:
        raise ValueError(f"unknown method '{method}'; choose one of {list(METHODS)}")
    if method == "dwa":
        from afst_rl.baselines.dwa import DWAConfig, DWAPolicy

        return LoadedPolicy(DWAPolicy(DWAConfig(**baseline_kwargs)), None, "dwa", {})
    if not checkpoint:
        raise ValueError(f"method '{method}' is learned: pass checkpoint=path/to/{method}.pt")
    return load_learned(checkpoint, expect_method=method, precision=precision)
