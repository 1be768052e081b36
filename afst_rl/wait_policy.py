"""OpenMP wait policy chosen at import: spin when the cores are free, wait passively when not.

OpenMP threads that spin between parallel regions answer the next one at once, which roughly
doubles the simulator's speed (many small kernels) and makes training about 1.5x faster on an
idle 2-core machine (afst-bench, ACTIVE against PASSIVE). Beside another CPU-bound job the same
spinning steals that job's cores. So a process that starts while another task is running on the
CPU waits passively, and one that starts on free cores spins. libgomp reads the policy once,
when torch loads it, so :func:`choose` runs in ``afst_rl/__init__.py`` ahead of any torch
import. A command line that asks for collector worker processes (``collector=ray``, or
``collector=multisync`` without ``workers=1``) waits passively too: the learner's idle threads would otherwise spin
while the workers collect (afst-bench --train collector=multisync beside another run: collection
1.30-1.43 s per epoch spinning against 0.92-0.96 s passive). A policy already in the
environment is kept, which is how collector workers inherit the parent's and how a user
overrides it (``OMP_WAIT_POLICY=PASSIVE afst-train ...``).

"Running" is the whole system's count (/proc/stat), so in a container on a busy host the policy
is passive. Reading it takes about 40 ms at the first import. A script that imports torch before
afst_rl keeps libgomp's default, and says so. This module must not import torch.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections.abc import MutableMapping, Sequence

VARIABLE = "OMP_WAIT_POLICY"
REASON_VARIABLE = "AFST_RL_WAIT_POLICY_REASON"  # "<POLICY>: <why>", for the start-up line
STAT = "/proc/stat"


def other_running_tasks(samples: int = 5, interval_s: float = 0.01, stat: str = STAT) -> int | None:
    """Median over ``samples`` reads (``interval_s`` [s] apart) of the tasks running on the CPU
    now, system-wide, this one excluded.

    Reads ``procs_running`` of ``stat`` (/proc/stat: runnable tasks, the reader included).
    Returns None where it cannot be read (not Linux).
    """
    counts = []
    for i in range(samples):
        try:
            with open(stat) as f:
                line = next((x for x in f if x.startswith("procs_running")), None)
        except OSError:
            return None
        if line is None:
            return None
        counts.append(int(line.split()[1]) - 1)
        if i + 1 < samples:
            time.sleep(interval_s)
    return max(0, int(statistics.median(counts)))


def spawns_workers(collector: str, workers: int) -> bool:
    """Whether the ``collector`` with ``workers`` runs collection in worker processes (the Ray
    collector always; multisync with more than one worker; sync never)."""
    return collector == "ray" or (collector == "multisync" and workers > 1)


def worker_processes_requested(argv: Sequence[str]) -> str | None:
    """The command-line overrides that ask for collector worker processes, else None.

    ``collector=`` (a ``+`` prefix and sweeps such as ``collector=sync,multisync`` allowed)
    together with ``workers=``, which defaults to the collector group's 2.
    """
    values: dict[str, tuple[list[str], str]] = {}
    for arg in argv:
        key, sep, value = arg.lstrip("+").partition("=")
        if sep and key in ("collector", "workers"):
            values[key] = ([v.strip() for v in value.split(",")], arg)
    if "collector" not in values:
        return None
    collectors, collector_arg = values["collector"]
    counts, workers_arg = values.get("workers", (["2"], ""))
    workers = [int(n) for n in counts if n.isdigit()] or [2]
    if any(spawns_workers(c, w) for c in collectors for w in workers):
        return " ".join(a for a in (collector_arg, workers_arg) if a)
    return None


def decide(others: int | None) -> tuple[str, str]:
    """(policy, reason) for ``others`` tasks running beside this process (None: unknown)."""
    if others is None:
        return "PASSIVE", f"could not read {STAT}"
    if others == 0:
        return "ACTIVE", "the cores were free at start-up"
    return "PASSIVE", f"{others} other task(s) were running at start-up"


def choose(
    environ: MutableMapping[str, str] = os.environ,
    argv: Sequence[str] | None = None,
    torch_loaded: bool | None = None,
) -> str | None:
    """Set ``OMP_WAIT_POLICY`` in ``environ`` unless it is set; return the policy in force.

    ``argv`` defaults to ``sys.argv[1:]``, ``torch_loaded`` to whether torch is imported
    already (then libgomp has read its default, and nothing is set: returns None).
    """
    loaded = "torch" in sys.modules if torch_loaded is None else torch_loaded
    policy = environ.get(VARIABLE, "")
    if policy:
        reason = environ.get(REASON_VARIABLE, "")
        if not reason.startswith(f"{policy}: "):  # set by the user, not inherited from us
            environ[REASON_VARIABLE] = f"{policy}: {VARIABLE} was set"
        return policy
    if loaded:
        environ[REASON_VARIABLE] = ": torch was imported before afst_rl, libgomp's default"
        return None
    workers_arg = worker_processes_requested(sys.argv[1:] if argv is None else argv)
    if workers_arg is not None:
        policy, reason = "PASSIVE", f"collector worker processes ({workers_arg})"
    else:
        policy, reason = decide(other_running_tasks())
    environ[VARIABLE] = policy
    environ[REASON_VARIABLE] = f"{policy}: {reason}"
    return policy


def _policy(environ: MutableMapping[str, str]) -> str:
    return environ.get(VARIABLE, "").strip().upper()


def spins(environ: MutableMapping[str, str] = os.environ) -> bool:
    """Whether this process's OpenMP threads spin while they wait."""
    return _policy(environ) == "ACTIVE"


def describe(environ: MutableMapping[str, str] = os.environ) -> str:
    """One line for start-up logs: how OpenMP threads wait, and why."""
    policy = _policy(environ)
    how = {"ACTIVE": "spin", "PASSIVE": "wait passively", "": "wait as libgomp's default"}
    reason = environ.get(REASON_VARIABLE, "").partition(": ")[2] or "chosen outside afst_rl"
    return f"OpenMP threads {how.get(policy, f'wait ({policy})')} ({reason})"
