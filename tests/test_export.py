"""afst-export: the decision network, ONNX and TorchScript against torch, the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from afst_rl import keys
from afst_rl.checkpoint import CheckpointError
from afst_rl.deploy import load_decision_net
from afst_rl.deploy.export import (
    decision_errors,
    export_onnx,
    export_torchscript,
    load_exported,
    main,
    parse_overrides,
)
from afst_rl.deploy.record import record_decisions

ROOT = Path(__file__).parents[1]
AFST = ROOT / "checkpoints" / "afst.pt"


@pytest.fixture(scope="module")
def net():
    return load_decision_net(AFST)


@pytest.fixture(scope="module")
def recording(net):
    return record_decisions(net, 1000, seed=123)


@pytest.fixture(scope="module")
def torch_actions(net, recording):
    with torch.no_grad():
        return net(torch.from_numpy(recording.local_map), torch.from_numpy(recording.goal)).numpy()


def test_decision_net_is_the_evaluated_policy(net, recording):
    """The same (v, omega, d) as afst-eval's deterministic policy through its transform."""
    from afst_rl.evaluation.policies import load_learned

    policy = load_learned(AFST).base_actions()
    obs = TensorDict(
        {
            keys.LOCAL_MAP: torch.from_numpy(recording.local_map[:64]),
            keys.GOAL: torch.from_numpy(recording.goal[:64]),
        },
        batch_size=[64],
    )
    with torch.no_grad():
        mine = net(obs[keys.LOCAL_MAP], obs[keys.GOAL])
    torch.testing.assert_close(mine, policy(obs), rtol=0, atol=0)


def test_onnxruntime_equals_torch_on_recorded_observations(net, recording, torch_actions, tmp_path):
    path = export_onnx(net, tmp_path / "afst.onnx", {"method": "afst"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afst.onnx"]  # one file, no .onnx.data
    out = load_exported(path)(recording.local_map, recording.goal)
    assert out.shape == (1000, 3) and out.dtype == np.float32
    err = decision_errors(torch_actions, out)
    assert err["arc"] <= 1e-5  # the arc driven: (v d, omega d, d), every decision
    assert err["moving"] <= 1e-5  # (v, omega, d) itself on every decision with d >= 0.1 s
    assert err["n_moving"] >= 500
    one = load_exported(path)(recording.local_map[:1], recording.goal[:1])  # batch size free
    assert one.shape == (1, 3)
    import onnx

    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert '"method": "afst"' in meta["afst_rl.config"]


def test_torchscript_equals_torch(net, recording, torch_actions, tmp_path):
    path = export_torchscript(net, tmp_path / "afst.torchscript.pt")
    out = load_exported(path)(recording.local_map, recording.goal)
    np.testing.assert_allclose(out, torch_actions, rtol=0, atol=1e-6)
    assert load_exported(path)(recording.local_map[:3], recording.goal[:3]).shape == (3, 3)


def test_decision_errors_arc_is_well_conditioned():
    ref = np.array([[0.6, 0.1, 0.002], [0.6, 0.2, 0.5]], np.float32)
    out = ref + np.array([[0.0, 1e-3, 0.0], [0.0, 0.0, 0.0]], np.float32)  # tiny-d row only
    err = decision_errors(ref, out)
    assert err["all"] == pytest.approx(1e-3, rel=1e-3)
    assert err["arc"] == pytest.approx(2e-6, rel=1e-2) and err["moving"] == 0.0
    assert err["n_moving"] == 1


def test_cli_exports_checks_and_times(tmp_path, capsys):
    out = tmp_path / "afst.onnx"
    status = main([f"checkpoint={AFST}", "format=onnx", f"out={out}", "verify=200", "runs=20"])
    text = capsys.readouterr().out
    assert status == 0 and out.is_file()
    assert "check on 200 recorded observations" in text and ": ok" in text
    for runtime in ("torch (eager)", "TorchScript", "onnxruntime"):
        assert runtime in text
    assert "batch 1, 1 thread(s)" in text


@pytest.mark.parametrize(
    "argv, match",
    [
        (["format=tflite"], "format must be one of"),
        (["checkpoint"], "expected key=value"),
        (["colour=red"], "expected key=value"),
        (["threads=0"], "threads must be >= 1"),
        (["threads=two"], "threads must be an integer, got 'two'"),
        (["tolerance=tight"], "tolerance must be a number, got 'tight'"),
        (["runs=-1"], "runs must be >= 0"),
    ],
)
def test_cli_bad_arguments(argv, match):
    with pytest.raises(ValueError, match=match):
        parse_overrides(argv)


def test_refuses_policies_without_one_decision_network():
    with pytest.raises(CheckpointError, match="only Gaussian actors"):
        load_decision_net(ROOT / "checkpoints" / "sddqn.pt")
    with pytest.raises(CheckpointError, match="not found"):
        load_decision_net(ROOT / "checkpoints" / "missing.pt")
