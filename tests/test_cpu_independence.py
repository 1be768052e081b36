"""The same table on every CPU (issue 36): the fp64 policy forward gives the same actions
whichever BLAS / oneDNN kernels run, and afst-eval pins ATen's kernels to AVX2.

Kernels for another CPU are chosen here by the libraries' own switches, in a fresh process:
MKL's code path (``MKL_CBWR=COMPATIBLE``: SSE2, no FMA, another summation order) and oneDNN's
instruction set (``ONEDNN_MAX_CPU_ISA=SSE41``). The float32 forward changes under them (so the
switches do change the kernels); the float64 one must not change in a single bit.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from afst_rl import kernel_pin
from afst_rl.deploy.policy import load_decision_net
from afst_rl.modules.precision import set_precision

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "checkpoints" / "afst.pt"
OTHER_KERNELS = {"MKL_CBWR": "COMPATIBLE", "ONEDNN_MAX_CPU_ISA": "SSE41"}

# (v, omega, d) of the shipped policy for the observations in argv[1], in fp32 and fp64
_CHILD = """
import sys, torch
torch.set_num_threads(int(sys.argv[3]))
from afst_rl.deploy.policy import load_decision_net
from afst_rl.modules.precision import set_precision
obs = torch.load(sys.argv[1])
net = load_decision_net(sys.argv[2])
out = {}
with torch.no_grad():
    for precision in ("fp32", "fp64"):
        out[precision] = set_precision(net, precision)(obs["local_map"], obs["goal"])
torch.save(out, sys.argv[1] + ".out")
"""


def _observations(n: int = 256) -> dict:
    """Local maps with the simulator's four levels and goals 0.5-8 m away, fixed by a seed."""
    g = torch.Generator().manual_seed(7)
    levels = torch.tensor([0.0, 1 / 3, 2 / 3, 1.0])
    local_map = levels[torch.randint(0, 4, (n, 1, 48, 48), generator=g)]
    goal = (torch.rand(n, 2, generator=g) - 0.5) * 16
    return {"local_map": local_map, "goal": goal}


def _child_actions(tmp_path, obs, env, threads=1) -> dict:
    path = tmp_path / f"obs{len(list(tmp_path.iterdir()))}.pt"
    torch.save(obs, path)
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path), str(CHECKPOINT), str(threads)],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return torch.load(str(path) + ".out")


def test_fp64_actions_do_not_depend_on_the_blas_or_onednn_kernels(tmp_path):
    obs = _observations()
    here = _child_actions(tmp_path, obs, {})
    other = _child_actions(tmp_path, obs, OTHER_KERNELS)
    two_threads = _child_actions(tmp_path, obs, {}, threads=2)
    assert not torch.equal(here["fp32"], other["fp32"])  # the switches do change the kernels
    assert torch.equal(here["fp64"], other["fp64"])
    assert torch.equal(here["fp64"], two_threads["fp64"])
    assert here["fp64"].dtype == torch.float32  # float32 actions, as the env takes them
    # the same policy: fp64 rounds to within float32's rounding of the fp32 forward
    torch.testing.assert_close(here["fp64"], here["fp32"], rtol=1e-4, atol=1e-5)


def test_fp64_is_the_same_network_and_restores_fp32():
    net = load_decision_net(CHECKPOINT)
    obs = _observations(8)
    with torch.no_grad():
        fp32 = net(obs["local_map"], obs["goal"])
        fp64 = set_precision(net, "fp64")(obs["local_map"], obs["goal"])
        again = set_precision(net, "fp32")(obs["local_map"], obs["goal"])
    assert {p.dtype for p in net.parameters()} == {torch.float32}
    assert torch.equal(fp32, again)
    # an independent float64 forward: the network's own layers, applied by hand
    inner = next(m for m in net.modules() if type(m).__name__ == "NavigationNet")
    with torch.no_grad():
        from afst_rl.modules.networks import goal_features

        double = inner.to(torch.float64)
        z = torch.cat(
            [
                double.cnn(obs["local_map"].double()),
                double.goal_mlp(goal_features(obs["goal"].double())),
            ],
            dim=-1,
        )
        loc = double.head(double.fuse(z)).float()
        inner.to(torch.float32)
    assert torch.equal(net.transform.to_base(loc), fp64)


def test_pin_asks_for_avx2_only_where_the_cpu_has_it_and_keeps_a_users_choice(tmp_path):
    with_avx2, without = tmp_path / "avx2", tmp_path / "sse"
    with_avx2.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma\n")
    without.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx\n")
    env: dict[str, str] = {}
    assert kernel_pin.pin(env, str(with_avx2)) and env == {"ATEN_CPU_CAPABILITY": "avx2"}
    env = {"ATEN_CPU_CAPABILITY": "default"}
    assert not kernel_pin.pin(env, str(with_avx2)) and env["ATEN_CPU_CAPABILITY"] == "default"
    env = {}
    assert not kernel_pin.pin(env, str(without)) and env == {}
    assert not kernel_pin.pin(env, str(tmp_path / "missing")) and env == {}


_RESTART = """
import os, sys
import torch
# torch fixes its kernels at its first use: these are the ones the process started with
print("capability", torch.backends.cpu.get_cpu_capability(), flush=True)
os.environ.pop("ATEN_CPU_CAPABILITY", None)  # as a user's shell: the variable unset
from afst_rl import kernel_pin
kernel_pin.ensure_pinned()
print("kept", flush=True)
"""


@pytest.mark.skipif(not kernel_pin.cpu_has_avx2(), reason="the pin needs a CPU with AVX2")
def test_a_script_with_torch_loaded_on_other_kernels_restarts_pinned(tmp_path):
    """A script that loaded torch with other kernels (here the scalar ones; AVX512 on an Intel
    machine) restarts itself with ATEN_CPU_CAPABILITY=avx2; once pinned, it carries on."""
    script = tmp_path / "script.py"
    script.write_text(_RESTART)
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "default"}
    done = subprocess.run(
        [sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["capability", "DEFAULT", "capability", "AVX2", "kept"]
    assert "restarting with ATEN_CPU_CAPABILITY=avx2" in done.stderr


def test_describe_says_whether_the_table_is_every_cpus():
    capability = torch.backends.cpu.get_cpu_capability()
    line = kernel_pin.describe("fp32")
    assert line.startswith(f"ATen kernels {capability}") and "precision=fp64" in line
    if capability == kernel_pin.CAPABILITY:
        assert kernel_pin.describe("fp64").endswith("episodes do not depend on the CPU")
    else:
        assert "ATEN_CPU_CAPABILITY=avx2 before torch loads" in kernel_pin.describe("fp64")
