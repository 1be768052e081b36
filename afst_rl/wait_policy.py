"""OpenMP wait policy chosen at import: spin when the cores are free, wait passively when not.

OpenMP threads that spin between parallel regions answer the next one at once, which roughly
doubles the simulator's speed (many small kernels) and makes training about 1.5x faster on an
idle 2-core machine (afst-bench, ACTIVE against PASSIVE). Beside another CPU-bound job the same
spinning steals that job's cores. So a process that starts while another task is running on the
CPU waits passively, and one that starts on free cores spins. libgomp reads the policy once,
when torch loads it, so :func:`choose` runs in ``afst_rl/__init__.py`` ahead of any torch
import. A command line that asks for collector worker processes (``collector=multisync`` or
``ray``, ``workers`` > 1) waits passively too: the learner's idle threads would otherwise spin
while the workers collect (afst-bench --train collector=multisync beside another run: collection
1.30-1.43 s per epoch spinning against 0.92-0.96 s passive). A policy already in the
environment is kept, which is how collector workers inherit the parent's and how a user
overrides it (``OMP_WAIT_POLICY=PASSIVE afst-train ...``).

This module must not import torch.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections.abc import MutableMapping, Sequence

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


def worker_processes_requested(argv: Sequence[str]) -> str | None:
    """The command-line override that asks for collector worker processes, else None.

    ``collector=multisync`` / ``collector=ray`` (or a sweep over values that include one) and
    ``workers=N`` with N > 1 count; a ``+``/``++`` prefix is allowed.
    """
    for arg in argv:
        key, sep, value = arg.lstrip("+").partition("=")
        if not sep:
            continue
        values = value.split(",")
        if key == "collector" and {"multisync", "ray"} & set(values):
            return arg
        if key == "workers" and any(v.strip().isdigit() and int(v) > 1 for v in values):
            return arg
    return None


def decide(others: int | None, workers_arg: str | None = None) -> tuple[str, str]:
    """(policy, reason) for ``others`` tasks running beside this process (None: unknown) and
    the override that asks for collector worker processes (None: none asked for)."""
    if workers_arg is not None:
        return "PASSIVE", f"collector worker processes ({workers_arg})"
    if others is None:
        return "PASSIVE", "could not read /proc/stat"
    if others == 0:
        return "ACTIVE", "the cores were free at start-up"
    return "PASSIVE", f"{others} other task(s) were running at start-up"


def choose(
    environ: MutableMapping[str, str] = os.environ, argv: Sequence[str] | None = None
) -> str:
    """Set ``OMP_WAIT_POLICY`` in ``environ`` unless it is set; return the policy in force.

    The reason is kept in ``AFST_RL_WAIT_POLICY_REASON`` for the start-up line of
    :func:`afst_rl.cpu.configure_threads`.
    """
    if environ.get(VARIABLE):
        environ.setdefault(REASON_VARIABLE, f"{VARIABLE} was set")
        return environ[VARIABLE]
    workers_arg = worker_processes_requested(sys.argv[1:] if argv is None else argv)
    policy, reason = decide(other_running_tasks() if workers_arg is None else 0, workers_arg)
    environ[VARIABLE] = policy
    environ[REASON_VARIABLE] = reason
    return policy


def spins(environ: MutableMapping[str, str] = os.environ) -> bool:
    """Whether this process's OpenMP threads spin while they wait."""
    return environ.get(VARIABLE, "").upper() == "ACTIVE"


def describe(environ: MutableMapping[str, str] = os.environ) -> str:
    """One line for start-up logs: how OpenMP threads wait, and why."""
    policy = environ.get(VARIABLE, "unset")
    how = {"ACTIVE": "spin", "PASSIVE": "wait passively"}.get(policy.upper(), f"wait ({policy})")
    return f"OpenMP threads {how} ({environ.get(REASON_VARIABLE, 'chosen outside afst_rl')})"
