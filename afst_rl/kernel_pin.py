"""ATen's CPU kernels pinned to AVX2 for evaluation, so a table is the same on every x86-64 CPU.

torch picks its elementwise kernels by CPU when it loads (``torch.backends.cpu.
get_cpu_capability()``: AVX512 on the project's Intel machines, AVX2 on the AMD ones). The
simulator runs in float32 on them, and kernels built for another instruction set fuse and
order operations differently: the first step of the same episode then differs in the last bit
of a reward or a local-map cell, and a closed loop turns that into another trajectory
(docs/reproducibility.md). The AVX2 kernels are the same machine code on every CPU that has
AVX2, so afst-eval asks for them (``ATEN_CPU_CAPABILITY=avx2``) before torch loads. The policy's
own kernels (BLAS, oneDNN) are made CPU-independent by its float64 forward instead
(:mod:`afst_rl.modules.precision`). Training is not pinned: it keeps the fastest kernels.

torch reads the variable once, at its first use of a kernel, so :func:`pin` runs before torch
is imported (afst-eval's console entry does), and :func:`ensure_pinned` restarts a script whose
torch already runs other kernels. This module must not import torch.
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

VARIABLE = "ATEN_CPU_CAPABILITY"
PINNED = "avx2"  # the widest instruction set all the project's x86-64 CPUs share
CAPABILITY = "AVX2"  # what torch.backends.cpu.get_cpu_capability() then reports


def cpu_has_avx2(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether the CPU lists the ``avx2`` and ``fma`` flags (False where cpuinfo is unreadable)."""
    try:
        with open(cpuinfo) as f:
            line = next((x for x in f if x.startswith("flags")), "")
    except OSError:
        return False
    flags = set(line.split(":", 1)[-1].split())
    return {"avx2", "fma"} <= flags


def pin(environ: MutableMapping[str, str] = os.environ, cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Ask for the AVX2 kernels in ``environ`` unless the variable is already set (a user's
    choice is kept) or the CPU has no AVX2 (nothing to pin to). Returns whether it set it."""
    if VARIABLE in environ or not cpu_has_avx2(cpuinfo):
        return False
    environ[VARIABLE] = PINNED
    return True


def ensure_pinned() -> None:
    """For a script's ``main``: pin the kernels if torch is not loaded yet; if it is, with
    kernels other than the pinned ones, start the script again with the variable set
    (``os.execv``, same interpreter and arguments). Never call it from library code or tests."""
    if "torch" not in sys.modules:
        pin()
        return
    import torch

    if torch.backends.cpu.get_cpu_capability() == CAPABILITY or not pin():
        return
    print(
        f"{os.path.basename(sys.argv[0])}: restarting with {VARIABLE}={PINNED} "
        "(the same table on every CPU, afst_rl/kernel_pin.py)",
        file=sys.stderr,
        flush=True,
    )
    os.execv(sys.executable, [sys.executable, *sys.orig_argv[1:]])


def describe(precision: str) -> str:
    """One line for afst-eval's start-up: the kernels that run, and whether the table is the
    one every CPU gives (ATen's AVX2 kernels and the fp64 policy forward) or this CPU's own."""
    import torch

    capability = torch.backends.cpu.get_cpu_capability()
    pinned = capability == CAPABILITY
    how = f"{VARIABLE}={os.environ.get(VARIABLE)}" if VARIABLE in os.environ else "this CPU's own"
    if pinned and precision == "fp64":
        verdict = "episodes do not depend on the CPU"
    else:
        fixes = []
        if not pinned:
            fixes.append(f"{VARIABLE}={PINNED} before torch loads (afst-eval does)")
        if precision != "fp64":
            fixes.append("precision=fp64")
        verdict = "episodes may differ on another CPU; for the shared table use " + " and ".join(
            fixes
        )
    return f"ATen kernels {capability} ({how}), policy forward {precision}: {verdict}"
