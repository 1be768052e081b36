"""``afst-export``: a checkpoint's decision as an ONNX or TorchScript graph, checked and timed.

    afst-export checkpoint=checkpoints/afst.pt format=onnx out=outputs/export/afst.onnx

The graph is :class:`~afst_rl.deploy.DecisionNet`: inputs ``local_map`` float32 [B, 1, 48, 48]
and ``goal`` float32 [B, 2] (robot frame: x forward, y left [m]); output ``action`` float32
[B, 3] = (v [m/s], omega [rad/s], d [s]), the policy's mean raw action through its
policy-action transform (TP-space for AFST), batch size B free. The checkpoint's config travels
inside the file (ONNX metadata ``afst_rl.config``, TorchScript extra file ``afst_rl.json``).

The command checks the exported graph against torch on ``verify`` observations recorded from
the simulator (fails above ``tolerance``) and prints the latency per decision at batch 1 on
``threads`` thread(s) of torch, TorchScript and onnxruntime. The ONNX path needs the
``export`` extra (``pip install -e ".[export]"``: onnx, onnxscript, onnxruntime).
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from afst_rl.deploy.policy import DecisionNet, load_decision_net
from afst_rl.deploy.record import record_decisions

FORMATS = ("onnx", "torchscript")
INPUTS = ("local_map", "goal")
OUTPUT = "action"
SUFFIX = {"onnx": ".onnx", "torchscript": ".torchscript.pt"}
EXPORT_EXTRA = "pip install -e '.[export]' (onnx, onnxscript, onnxruntime)"


def _example(batch: int = 2) -> tuple[torch.Tensor, torch.Tensor]:
    local_map = torch.full((batch, 1, 48, 48), 1.0 / 3.0)
    goal = torch.tensor([[2.0, 0.5]]).expand(batch, 2).contiguous()
    return local_map, goal


@contextlib.contextmanager
def _quiet():
    """Silence the exporters' progress lines and warnings (missing torchvision ops etc.)."""
    loggers = [logging.getLogger(n) for n in ("torch.onnx", "torch.export", "torch._dynamo")]
    levels = [lg.level for lg in loggers]
    with warnings.catch_warnings(), contextlib.redirect_stdout(sys.stderr):
        warnings.simplefilter("ignore")
        for lg in loggers:
            lg.setLevel(logging.ERROR)
        try:
            yield
        finally:
            for lg, level in zip(loggers, levels, strict=True):
                lg.setLevel(level)


def export_torchscript(net: DecisionNet, path: str | Path, config: dict | None = None) -> Path:
    """Trace ``net`` (batch size stays free) and save it with the config as an extra file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _quiet(), torch.no_grad():
        traced = torch.jit.trace(net, _example())
    torch.jit.save(traced, str(path), _extra_files={"afst_rl.json": json.dumps(config or {})})
    return path


def export_onnx(net: DecisionNet, path: str | Path, config: dict | None = None) -> Path:
    """torch.onnx (dynamo) export of ``net`` with a free batch dimension, into the one file
    ``path`` (weights inside, no ``.onnx.data`` beside it); config as metadata."""
    try:
        import onnx
        import onnxscript  # noqa: F401  (torch's ONNX exporter needs it)
    except ImportError as err:
        raise ImportError(f"ONNX export needs the export extra: {EXPORT_EXTRA}") from err
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    batch = torch.export.Dim("batch")
    with _quiet():
        torch.onnx.export(
            net,
            _example(),
            str(path),
            dynamo=True,
            input_names=list(INPUTS),
            output_names=[OUTPUT],
            dynamic_shapes={"local_map": {0: batch}, "goal": {0: batch}},
            verbose=False,
            external_data=False,  # one self-contained .onnx file (the weights are ~1 MB)
        )
    model = onnx.load(str(path))
    entry = model.metadata_props.add()
    entry.key, entry.value = "afst_rl.config", json.dumps(config or {})
    onnx.save(model, str(path))
    return path


def onnx_session(path: str | Path, threads: int = 1):
    """onnxruntime CPU session on ``threads`` thread(s)."""
    try:
        import onnxruntime as ort
    except ImportError as err:
        raise ImportError(f"onnxruntime is part of the export extra: {EXPORT_EXTRA}") from err
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = threads
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def load_exported(path: str | Path, threads: int = 1) -> Callable[..., np.ndarray]:
    """An exported file as ``f(local_map, goal) -> action`` on numpy arrays [B, ...].

    A training checkpoint (afst-train's ``.pt``) is refused with a CheckpointError that says
    how to run it (``Planner.from_checkpoint``) or export it."""
    path = Path(path)
    if path.suffix == ".onnx":
        session = onnx_session(path, threads)
        return lambda local_map, goal: session.run(None, {INPUTS[0]: local_map, INPUTS[1]: goal})[0]
    try:
        module = torch.jit.load(str(path))
    except RuntimeError:
        refusal = _training_checkpoint_error(path)
        if refusal is None:
            raise
        raise refusal from None

    def run(local_map: np.ndarray, goal: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return module(torch.from_numpy(local_map), torch.from_numpy(goal)).numpy()

    return run


def _training_checkpoint_error(path: Path) -> Exception | None:
    """The CheckpointError for a training checkpoint at ``path`` (a torch file holding a
    "config" or "policy"), which TorchScript cannot load; None for any other file."""
    from afst_rl.checkpoint import CheckpointError

    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # not a torch file either: TorchScript's own error stands
        return None
    if not (isinstance(payload, dict) and ("config" in payload or "policy" in payload)):
        return None
    return CheckpointError(
        f"'{path}' is a training checkpoint (afst-train's .pt), not an afst-export file; "
        f"run it with Planner.from_checkpoint('{path}'), or export it first with "
        f"afst-export checkpoint={path} format=onnx and load the .onnx file it writes "
        f"(outputs/export/{path.name.split('.')[0]}.onnx)"
    )


MOVING_D = 0.1  # [s] decisions at least this long are compared element-wise


def decision_errors(ref: np.ndarray, out: np.ndarray) -> dict:
    """Largest differences between two [T, 3] (v, omega, d) arrays.

    (v, omega, d) itself is ill-conditioned where the TP action is near zero: v = v_TP / k,
    omega = omega_TP / k with k = d / tau_TP -> 0, so float32 rounding of the network's output
    (~1e-7) grows by 1 / k (torch differs from itself by ~3e-5 there between batch sizes). The
    arc the robot drives, (v d, omega d, d) = tau_TP (v_TP, omega_TP, k), is well-conditioned.

    Returns:
        ``arc``: over all rows, of (v d [m], omega d [rad], d [s]); ``moving``: of (v, omega, d)
        over rows with d >= ``MOVING_D`` (``n_moving`` of them); ``all``: of (v, omega, d).
    """

    def arc(a: np.ndarray) -> np.ndarray:
        return np.stack([a[:, 0] * a[:, 2], a[:, 1] * a[:, 2], a[:, 2]], axis=1)

    diff = np.abs(out - ref)
    moving = ref[:, 2] >= MOVING_D
    return {
        "arc": float(np.abs(arc(out) - arc(ref)).max()),
        "moving": float(diff[moving].max()) if moving.any() else 0.0,
        "n_moving": int(moving.sum()),
        "all": float(diff.max()),
    }


def latency_ms(
    fn: Callable[[], object], runs: int = 2000, warmup: int = 100
) -> tuple[float, float]:
    """(median, 90th percentile) wall time of one call of ``fn`` [ms]."""
    for _ in range(warmup):
        fn()
    times = np.empty(runs)
    for i in range(runs):
        start = time.perf_counter()
        fn()
        times[i] = time.perf_counter() - start
    return float(np.median(times) * 1e3), float(np.percentile(times, 90) * 1e3)


# ------------------------------------------------------------------------------------- CLI
DEFAULTS = {
    "checkpoint": "checkpoints/afst.pt",
    "format": "onnx",
    "out": None,  # outputs/export/<checkpoint name>.onnx | .torchscript.pt
    "verify": 1000,  # recorded observations to compare against torch (0: skip)
    "tolerance": 1e-5,  # largest accepted |exported - torch|
    "threads": 1,
    "runs": 2000,  # timed calls per runtime (0: skip the latency table)
}


def parse_overrides(argv: list[str]) -> dict:
    """``key=value`` arguments over :data:`DEFAULTS`; a ValueError that names the key (and the
    valid keys) for anything else."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    args = dict(DEFAULTS)
    for item in argv:
        try:  # read as Hydra reads afst-train's and afst-eval's overrides (quotes and all)
            override = parser.parse_override(item)
            key, value = override.key_or_group, override.value()
        except HydraException:
            key, value = None, None
        if key not in DEFAULTS or "=" not in item:
            raise ValueError(f"expected key=value with key in {sorted(DEFAULTS)}, got {item!r}")
        if value is None:  # key=null
            if key != "out":
                raise ValueError(f"{key} needs a value, got null")
            args[key] = None
            continue
        value = str(value)
        try:
            if key in ("verify", "threads", "runs"):
                args[key] = int(value)
            elif key == "tolerance":
                args[key] = float(value)
            else:
                args[key] = value
        except ValueError:
            kind = "a number" if key == "tolerance" else "an integer"
            raise ValueError(f"{key} must be {kind}, got {value!r}") from None
    if args["format"] not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {args['format']!r}")
    if args["threads"] < 1:
        raise ValueError(f"threads must be >= 1, got {args['threads']}")
    for key in ("verify", "runs"):
        if args[key] < 0:
            raise ValueError(f"{key} must be >= 0, got {args[key]}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_overrides(sys.argv[1:] if argv is None else argv)
    torch.set_num_threads(args["threads"])
    checkpoint = Path(args["checkpoint"])
    net = load_decision_net(checkpoint)
    from afst_rl.checkpoint import load_checkpoint

    config = load_checkpoint(checkpoint)["config"]
    fmt = args["format"]
    out = Path(args["out"] or f"outputs/export/{checkpoint.name.split('.')[0]}{SUFFIX[fmt]}")
    exporter = export_onnx if fmt == "onnx" else export_torchscript
    exporter(net, out, config)
    print(f"exported {checkpoint} -> {out} [{fmt}]")
    print(
        "  inputs local_map float32 [B, 1, 48, 48], goal float32 [B, 2] (robot frame, m); "
        "output action float32 [B, 3] = (v m/s, omega rad/s, d s)"
    )
    exported = load_exported(out, args["threads"])
    status = 0
    if args["verify"] > 0:
        rec = record_decisions(net, args["verify"], seed=123)
        with torch.no_grad():
            ref = net(torch.from_numpy(rec.local_map), torch.from_numpy(rec.goal)).numpy()
        err = decision_errors(ref, exported(rec.local_map, rec.goal))
        ok = max(err["arc"], err["moving"]) <= args["tolerance"]
        status = 0 if ok else 1
        print(
            f"  check on {len(ref)} recorded observations, max |{fmt} - torch| "
            f"(tolerance {args['tolerance']:.0e}): {'ok' if ok else 'FAILED'}\n"
            f"    driven arc (v d [m], omega d [rad], d [s]), all decisions: {err['arc']:.2e}\n"
            f"    (v, omega, d), the {err['n_moving']} decisions with d >= {MOVING_D} s: "
            f"{err['moving']:.2e}\n"
            f"    (v, omega, d), all decisions: {err['all']:.2e} (near-zero TP actions: "
            "v, omega = TP action / k with k -> 0 amplify float32 rounding)"
        )
    if args["runs"] > 0:
        print_latency(net, out if fmt == "onnx" else None, args["threads"], args["runs"])
    return status


def print_latency(net: DecisionNet, onnx_path: Path | None, threads: int, runs: int) -> None:
    """Latency per decision at batch 1 of torch eager, TorchScript and onnxruntime."""
    local_map, goal = (x[:1] for x in _example())
    np_map, np_goal = local_map.numpy(), goal.numpy()
    rows = []
    with torch.inference_mode():
        rows.append(("torch (eager)", latency_ms(lambda: net(local_map, goal), runs)))
    with tempfile.TemporaryDirectory() as tmp:
        scripted = load_exported(export_torchscript(net, Path(tmp) / "net.torchscript.pt"))
        rows.append(("TorchScript", latency_ms(lambda: scripted(np_map, np_goal), runs)))
        try:
            path = onnx_path or export_onnx(net, Path(tmp) / "net.onnx")
            session = load_exported(path, threads)
            rows.append(("onnxruntime", latency_ms(lambda: session(np_map, np_goal), runs)))
        except ImportError as err:
            rows.append(("onnxruntime", str(err)))
    print(f"  latency per decision, batch 1, {threads} thread(s), median / p90 of {runs} calls:")
    for name, value in rows:
        text = f"{value[0]:.3f} / {value[1]:.3f} ms" if isinstance(value, tuple) else value
        print(f"    {name:14s} {text}")
