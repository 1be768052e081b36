"""OpenMP wait policy chosen at import: spin when the cores are free, wait passively when not.

OpenMP threads that spin between parallel regions answer the next one at once, which roughly
doubles the simulator's speed (many small kernels) and makes training about 1.5x faster on an
idle 2-core machine (afst-bench, ACTIVE against PASSIVE). Beside another CPU-bound job the same
spinning steals that job's cores. So a process that starts while another task is running on the
CPU waits passively, and one that starts on free cores spins. libgomp reads the policy once,
when torch loads it, so :func:`choose` runs in ``afst_rl/__init__.py`` ahead of any torch
import. A policy already in the environment is kept, which is how collector workers inherit the
parent's and how a user overrides it (``OMP_WAIT_POLICY=PASSIVE afst-train ...``).

This module must not import torch.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import MutableMapping

VARIABLE = "OMP_WAIT_POLICY"
REASON_VARIABLE = "AFST_RL_WAIT_POLICY_REASON"


def other_running_tasks(samples: int = 5, interval_s: float = 0.01) -> int | None:
    """Median over ``samples`` reads of the tasks running on the CPU now, this one excluded.

    Reads ``procs_running`` of ``/proc/stat`` (runnable tasks, the reader included). Returns
    None where /proc/stat is missing (not Linux).
    """
    counts = []
    for i in range(samples):
        try:
            with open("/proc/stat") as f:
                line = next((x for x in f if x.startswith("procs_running")), None)
        except OSError:
            return None
        if line is None:
            return None
        counts.append(int(line.split()[1]) - 1)
        if i + 1 < samples:
            time.sleep(interval_s)
    return max(0, int(statistics.median(counts)))


def decide(others: int | None) -> tuple[str, str]:
    """(policy, reason) for ``others`` tasks running beside this process (None: unknown)."""
    if others is None:
        return "PASSIVE", "could not read /proc/stat"
    if others == 0:
        return "ACTIVE", "the cores were free at start-up"
    return "PASSIVE", f"{others} other task(s) were running at start-up"


def choose(environ: MutableMapping[str, str] = os.environ) -> str:
    """Set ``OMP_WAIT_POLICY`` in ``environ`` unless it is set; return the policy in force.

    The reason is kept in ``AFST_RL_WAIT_POLICY_REASON`` for the start-up line of
    :func:`afst_rl.cpu.configure_threads`.
    """
    if environ.get(VARIABLE):
        environ.setdefault(REASON_VARIABLE, f"{VARIABLE} was set")
        return environ[VARIABLE]
    policy, reason = decide(other_running_tasks())
    environ[VARIABLE] = policy
    environ[REASON_VARIABLE] = reason
    return policy


def describe(environ: MutableMapping[str, str] = os.environ) -> str:
    """One line for start-up logs: how OpenMP threads wait, and why."""
    policy = environ.get(VARIABLE, "unset")
    how = {"ACTIVE": "spin", "PASSIVE": "wait passively"}.get(policy.upper(), f"wait ({policy})")
    return f"OpenMP threads {how} ({environ.get(REASON_VARIABLE, 'chosen outside afst_rl')})"
