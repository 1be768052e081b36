"""One process trains a run folder at a time: ``run.lock`` holds the PID and host of the process
that trains it, from the start of training (before a resume rewinds anything) to its end.

A second process is refused by name (:class:`RunBusyError`); a lock left by a process that is
gone (same host, PID no longer running) is removed, and said.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
from collections.abc import Iterator
from pathlib import Path

from afst_rl.checkpoint import CheckpointError

LOCK_NAME = "run.lock"
_HELD: set[Path] = set()  # the run folders this process holds (run_lock nests)


class RunBusyError(CheckpointError):
    """The run folder is being trained by another process (its run.lock)."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _holder(lock: Path) -> tuple[int, str]:
    """(PID, host) that ``lock`` names; FileNotFoundError when it is gone, ValueError (or
    another OSError) when it does not read."""
    try:
        holder = json.loads(lock.read_text())
        pid, host = int(holder["pid"]), str(holder["host"])
    except (KeyError, TypeError) as err:
        raise ValueError(f"{lock}: {err}") from None
    if pid <= 0:
        raise ValueError(f"{lock}: pid {pid}")
    return pid, host


def _claim(lock: Path) -> bool:
    """Create ``lock`` holding this process's PID and host; False when it exists."""
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w") as f:
        f.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}) + "\n")
    return True


def _acquire(run_dir: str | Path, lock: Path) -> None:
    """Claim ``lock``, clearing a stale one; a RunBusyError when a live process holds it."""
    while not _claim(lock):
        try:
            pid, host = _holder(lock)
        except FileNotFoundError:
            continue  # released meanwhile: claim again
        except (OSError, ValueError):
            raise RunBusyError(
                f"{run_dir} has a {LOCK_NAME} that does not read (a process may be writing "
                f"it); if no process trains this run, delete {lock}"
            ) from None
        if host != socket.gethostname():
            raise RunBusyError(
                f"{run_dir} is being trained by process {pid} on host {host} ({LOCK_NAME}); "
                f"wait for it or stop it (if that process is gone, delete {lock})"
            )
        if pid != os.getpid() and _alive(pid):
            raise RunBusyError(
                f"{run_dir} is being trained by process {pid} ({LOCK_NAME}); wait for it or stop it"
            )
        lock.unlink(missing_ok=True)
        print(
            f"afst-train: removed {lock}, left by process {pid}, which is no longer running",
            flush=True,
        )


@contextlib.contextmanager
def run_lock(run_dir: str | Path) -> Iterator[Path]:
    """Hold ``run_dir/run.lock`` while the body trains into ``run_dir`` (see the module
    docstring). The lock is removed when the body ends, however it ends; nested calls of one
    process on one folder hold it once. A folder this call had to create is removed again
    when nothing was written into it."""
    folder = Path(run_dir).resolve()
    if folder in _HELD:
        yield folder / LOCK_NAME
        return
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_NAME
    try:
        _acquire(run_dir, lock)
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    _HELD.add(folder)
    try:
        yield lock
    finally:
        _HELD.discard(folder)
        with contextlib.suppress(OSError, ValueError):
            if _holder(lock)[0] == os.getpid():  # not one another process took after a removal
                lock.unlink(missing_ok=True)
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # a run refused before it wrote anything leaves no folder
