"""Atomic checkpoints that load with ``weights_only=True``, and policies rebuilt from them.

A save writes ``<name>.<random>.tmp`` beside the target and renames it over the target, so a
checkpoint on disk is always whole: a kill during a save leaves at worst that temporary file,
which :func:`remove_stray_temporaries` deletes when the next run starts in the folder.

A checkpoint that cannot be read all the same (cut short by a copy, a full disk, a foreign file
named ``.pt``) is reported as "not a checkpoint". Resuming from it fails with that error and the
list of the run's checkpoints that do read (``best.pt``, ...): training never falls back to an
older checkpoint by itself, since that would quietly redo or lose epochs.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import torch

CHECKPOINT_VERSION = 1
SHIPPED = Path(__file__).resolve().parents[1] / "checkpoints"  # the repository's trained policies


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable or does not fit the requested networks."""


def _write_atomic(path: Path, write, binary: bool) -> Path:
    """Call ``write(f)`` on a temporary file beside ``path``, flush it to disk and rename it over
    ``path``: a kill leaves the old file or the new one, never half of either."""
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def save_checkpoint(path: str | Path, payload: dict) -> Path:
    """Write ``payload`` (tensors, numbers, strings, lists, dicts only) atomically.

    The file is written to a temporary name in the same folder and renamed over ``path``, so an
    interrupted save never destroys the previous checkpoint.
    """
    path = Path(path)
    payload = {"version": CHECKPOINT_VERSION, **payload}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return _write_atomic(path, lambda f: torch.save(payload, f), binary=True)
    except OSError as err:  # a full disk, a read-only or vanished folder
        kept = " (the previous one is intact)" if path.is_file() else ""
        raise CheckpointError(
            f"cannot write checkpoint '{path}': {err.strerror or err}{kept}; free disk space or "
            "make the run folder writable, then continue with resume=<its last.pt>"
        ) from err


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` as :func:`save_checkpoint` writes a checkpoint (atomically)."""
    return _write_atomic(Path(path), lambda f: f.write(text), binary=False)


def load_checkpoint(path: str | Path) -> dict:
    """Load a checkpoint with ``weights_only=True``; clear errors for missing or foreign files."""
    path = Path(path)
    if not path.is_file():
        where = "" if path.is_absolute() else f", looked for {path.resolve()}"
        raise CheckpointError(
            f"checkpoint not found: '{path}'{where}; train one with afst-train, or point at a "
            f"shipped one: checkpoint={SHIPPED / 'afst.pt'}"
        )
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        reason = (str(err).strip().splitlines() or [type(err).__name__])[0]
        raise CheckpointError(
            f"'{path}' is not a checkpoint: torch.load cannot read it ({reason}); a text or "
            "random file, or one cut short by an interrupted copy, reads like this"
        ) from err
    if not isinstance(payload, dict) or "policy" not in payload or "arch" not in payload:
        raise CheckpointError(f"'{path}' is not an afst_rl checkpoint (no 'policy'/'arch' entries)")
    return payload


def weights_only(payload: dict) -> dict:
    """``payload`` without its optimisers' states (the ``*_opt`` entries: Adam's moments, twice
    the weights' size): enough to evaluate, deploy or start a run from (``init_from=``), not to
    resume one. Marked ``weights_only: True`` so that a resume can say why it is refused."""
    kept = {k: v for k, v in payload.items() if not k.endswith("_opt") and k != "version"}
    return {**kept, "weights_only": True}


def remove_stray_temporaries(folder: str | Path) -> list[Path]:
    """Delete the ``*.pt.*.tmp`` files that a save interrupted by a kill left in ``folder``;
    returns them. (A finished save renames its temporary file, so any left over is garbage.)"""
    stray = sorted(Path(folder).glob("*.pt.*.tmp"))
    for path in stray:
        path.unlink(missing_ok=True)
    return stray


def load_state(module: torch.nn.Module, state: dict, what: str, path: str | Path = "") -> None:
    """``module.load_state_dict(state)`` with an error that names the mismatch."""
    try:
        module.load_state_dict(state)
    except RuntimeError as err:
        first = str(err).splitlines()[0:4]
        raise CheckpointError(
            f"checkpoint {path} does not fit the {what} network: the architecture differs "
            f"(check method/ablation/network settings against the checkpoint's config). {' '.join(first)}"
        ) from err


def load_optimizer(optimizer: torch.optim.Optimizer, state: dict, lr: float) -> None:
    """Restore an optimiser's state from a checkpoint (Adam's moments and step counts) with the
    learning rate ``lr`` of the run that continues: the saved state carries the rate it was
    saved with, which would silently undo a resumed run's new ``policy_lr`` / ``value_lr`` /
    ``q_lr``."""
    optimizer.load_state_dict(state)
    for group in optimizer.param_groups:
        group["lr"] = lr
