"""CPU thread budget: torch threads per process such that workers x threads <= cores."""

from __future__ import annotations

import os
import sys

import torch

from afst_rl import wait_policy


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, which containers and taskset narrow)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - macOS / Windows
        return os.cpu_count() or 1


def resolve_threads(requested: int = 0, workers: int = 1) -> int:
    """Torch threads per process.

    Args:
        requested: an explicit count (the ``threads=`` option); 0 picks the default.
        workers: processes that compute at the same time (collector workers).

    Returns:
        ``requested`` if > 0, else ``max(1, cores // workers)``.
    """
    if not isinstance(requested, int) or isinstance(requested, bool) or requested < 0:
        raise ValueError(f"threads must be an integer >= 0 (0 = automatic), got {requested!r}")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    return requested or max(1, available_cores() // workers)


def configure_threads(requested: int = 0, workers: int = 1, who: str = "afst_rl") -> int:
    """Set torch's intra-op threads for this process, print the choice, return it."""
    threads = resolve_threads(requested, workers)
    torch.set_num_threads(threads)
    how = "threads= option" if requested else f"{available_cores()} cores / {workers} process(es)"
    print(
        f"{who}: {threads} torch thread(s) per process ({how}); {wait_policy.describe()}",
        file=sys.stderr,
        flush=True,
    )
    return threads


# CPU features that decide the networks' kernels: AVX-512 for fp32, AVX-512 BF16 and AMX for bf16.
CPU_FLAGS = ("avx2", "avx512f", "avx512_bf16", "amx_tile", "amx_bf16")

_ONEDNN_PROBE = """
import torch
conv = torch.nn.Conv2d(1, 8, 3).to(memory_format=torch.channels_last)
x = torch.rand(4, 1, 16, 16).contiguous(memory_format=torch.channels_last)
conv(x)
with torch.autocast("cpu", dtype=torch.bfloat16):
    conv(x)
"""


def cpu_flags() -> list[str]:
    """The flags of :data:`CPU_FLAGS` that /proc/cpuinfo lists (empty where it does not exist)."""
    try:
        text = open("/proc/cpuinfo").read()
    except OSError:  # pragma: no cover - not Linux
        return []
    line = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
    have = set(line.split(":", 1)[-1].split())
    return [f for f in CPU_FLAGS if f in have]


def onednn_conv_kernels(timeout: float = 60.0) -> dict[str, str]:
    """{"fp32": kernel, "bf16": kernel}: the oneDNN implementation that runs a small channels-last
    convolution in each precision (``ONEDNN_VERBOSE=1`` in a subprocess, e.g.
    ``brg_conv_fwd:avx10_1_512_amx``); "?" where the probe shows none."""
    import subprocess

    env = {**os.environ, "ONEDNN_VERBOSE": "1", "OMP_NUM_THREADS": "1"}
    try:
        out = subprocess.run(
            [sys.executable, "-c", _ONEDNN_PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    kernels = {}
    for line in out.splitlines():
        fields = line.split(",")
        if len(fields) > 7 and fields[3] == "exec" and fields[5] == "convolution":
            kind = "bf16" if "src:bf16" in fields[8] else "fp32"
            kernels.setdefault(kind, fields[6])
    return {k: kernels.get(k, "?") for k in ("fp32", "bf16")}


def describe_cpu() -> str:
    """One line for benchmark headers: the CPU's vector / matrix flags, torch's CPU capability,
    whether bf16 runs natively, and oneDNN's convolution kernel per precision."""
    from afst_rl.modules.precision import bf16_supported

    kernels = onednn_conv_kernels()
    return (
        f"CPU flags {' '.join(cpu_flags()) or 'none of ' + ' '.join(CPU_FLAGS)}; torch CPU "
        f"capability {torch.backends.cpu.get_cpu_capability()}; native bf16 "
        f"{'yes' if bf16_supported() else 'no (precision=bf16 runs fp32)'}; oneDNN conv kernels: "
        f"fp32 {kernels['fp32']}, bf16 {kernels['bf16']}"
    )
