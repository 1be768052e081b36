"""Numeric precision of the networks: float32, bfloat16 mixed precision on CPUs with AMX /
AVX-512 BF16 (oneDNN runs bf16 convolutions and matrix products on them), or, for evaluation,
a float64 forward whose outputs are rounded to float32.

Why fp64 for evaluation: BLAS and oneDNN pick their kernels by CPU (AVX-512 on one machine,
AVX2 on another) and each sums in its own order, so a float32 forward differs by about 1e-7
between CPUs, and a closed loop turns that into another trajectory (docs/reproducibility.md).
In float64 the same differences are about 1e-16, and rounding the result to float32 hides them
except when a value lies within that distance of a rounding boundary (about 1 in 1e8 values):
the actions, and so the episodes, are the same whichever kernels ran.

Mixed precision here means: the networks' layers up to the head run under
``torch.autocast("cpu", dtype=torch.bfloat16)``; their weights (the optimisers' master copy and
state), the head, the log-probabilities, the PPO ratio, the losses and EGAE stay float32
(:class:`afst_rl.modules.networks.NavigationNet`).
"""

from __future__ import annotations

import functools
import sys

import torch
from torch import nn

from afst_rl.modules.networks import NavigationNet

PRECISIONS = ("fp32", "bf16")  # training
# evaluation also runs the float64 forward (float32 actions): the same episodes on every CPU
EVAL_PRECISIONS = (*PRECISIONS, "fp64")


@functools.cache
def bf16_supported() -> bool:
    """True when oneDNN has native bf16 kernels on this CPU (AVX-512 BF16 or AMX)."""
    return bool(
        torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported()
    )


def check_precision(precision: str, choices: tuple[str, ...] = EVAL_PRECISIONS) -> str:
    """``precision`` itself, or ValueError naming the valid ``choices``."""
    if precision not in choices:
        raise ValueError(f"precision must be one of {choices}, got {precision!r}")
    return precision


def resolve_precision(precision: str, who: str = "afst_rl") -> str:
    """The precision to run: ``precision``, or "fp32" with a one-line notice on stderr when bf16
    is asked for on a CPU without native bf16 kernels (emulated bf16 is slower than fp32)."""
    if check_precision(precision) == "bf16" and not bf16_supported():
        print(
            f"{who}: precision=bf16 asked for, but this CPU has no native bf16 kernels "
            f"(no AVX-512 BF16 / AMX; torch reports {torch.backends.cpu.get_cpu_capability()}); "
            "running in fp32",
            file=sys.stderr,
            flush=True,
        )
        return "fp32"
    return precision


def set_precision(module: nn.Module, precision: str) -> nn.Module:
    """Run every :class:`NavigationNet` inside ``module`` in ``precision``; returns ``module``.
    "fp64" turns those networks' weights to float64 (for evaluation: an optimiser holding the
    float32 weights would no longer see them); the others keep or restore float32."""
    check_precision(precision)
    for m in module.modules():
        if isinstance(m, NavigationNet):
            m.precision = precision
            m.to(torch.float64 if precision == "fp64" else torch.float32)
    return module


def module_precision(module: nn.Module) -> str:
    """The precision the networks in ``module`` run in ("fp32" when it holds none)."""
    found = {m.precision for m in module.modules() if isinstance(m, NavigationNet)}
    if len(found) > 1:
        raise ValueError(f"the networks of one module run in different precisions: {found}")
    return found.pop() if found else "fp32"
