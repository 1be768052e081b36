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
