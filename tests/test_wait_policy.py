"""The OpenMP wait policy chosen at import: spin on free cores, passive beside another task."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from afst_rl import wait_policy


def test_decide():
    assert wait_policy.decide(0)[0] == "ACTIVE"
    assert wait_policy.decide(1) == ("PASSIVE", "1 other task(s) were running at start-up")
    assert wait_policy.decide(3)[0] == "PASSIVE"
    assert wait_policy.decide(None)[0] == "PASSIVE"  # unknown: the safe choice


@pytest.mark.parametrize(
    ("text", "others"),
    [
        ("cpu 1 2 3\nprocs_running 1\nprocs_blocked 0\n", 0),  # the reader alone
        ("procs_running 4\n", 3),
        ("cpu 1 2 3\n", None),  # no such line
    ],
)
def test_other_running_tasks_reads_proc_stat(tmp_path, text, others):
    stat = tmp_path / "stat"
    stat.write_text(text)
    assert wait_policy.other_running_tasks(samples=3, interval_s=0, stat=str(stat)) == others
    assert wait_policy.other_running_tasks(stat=str(tmp_path / "missing")) is None


def test_choose_sets_from_the_running_tasks(monkeypatch):
    for others, policy, word in ((0, "ACTIVE", "spin"), (2, "PASSIVE", "wait passively")):
        monkeypatch.setattr(wait_policy, "other_running_tasks", lambda n=others: n)
        env: dict[str, str] = {}
        assert wait_policy.choose(env, argv=[], torch_loaded=False) == policy
        assert env["OMP_WAIT_POLICY"] == policy
        assert (
            wait_policy.describe(env) == f"OpenMP threads {word} ({wait_policy.decide(others)[1]})"
        )


def test_choose_keeps_a_policy_already_set_and_says_who_set_it(monkeypatch):
    monkeypatch.setattr(wait_policy, "other_running_tasks", lambda: 0)
    env = {"OMP_WAIT_POLICY": "PASSIVE"}
    assert wait_policy.choose(env, argv=[], torch_loaded=False) == "PASSIVE"
    assert env["OMP_WAIT_POLICY"] == "PASSIVE"
    assert wait_policy.describe(env) == "OpenMP threads wait passively (OMP_WAIT_POLICY was set)"
    # a collector worker inherits the parent's policy with its reason
    child = {"OMP_WAIT_POLICY": "ACTIVE", wait_policy.REASON_VARIABLE: "ACTIVE: free cores"}
    wait_policy.choose(child, argv=[], torch_loaded=False)
    assert wait_policy.describe(child) == "OpenMP threads spin (free cores)"
    # a parent's reason does not stick to a policy the user changed
    child["OMP_WAIT_POLICY"] = "PASSIVE"
    wait_policy.choose(child, argv=[], torch_loaded=False)
    assert wait_policy.describe(child).endswith("(OMP_WAIT_POLICY was set)")


def test_torch_imported_first_keeps_libgomps_default(monkeypatch):
    monkeypatch.setattr(wait_policy, "other_running_tasks", lambda: 0)
    env: dict[str, str] = {}
    assert wait_policy.choose(env, argv=[], torch_loaded=True) is None
    assert "OMP_WAIT_POLICY" not in env and not wait_policy.spins(env)
    assert wait_policy.describe(env).startswith("OpenMP threads wait as libgomp's default (torch")


def test_worker_processes_on_the_command_line_wait_passively(monkeypatch):
    requested = wait_policy.worker_processes_requested
    assert requested(["seed=0", "collector=multisync"]) == "collector=multisync"
    assert requested(["+collector=ray", "workers=1"]) == "+collector=ray workers=1"
    assert requested(["collector=sync,multisync"]) == "collector=sync,multisync"  # a sweep
    assert requested(["collector=multisync", "workers=3"]) == "collector=multisync workers=3"
    assert requested(["collector=multisync", "workers=1"]) is None  # in-process
    assert requested(["workers=2"]) is None  # the sync collector starts no workers
    assert requested(["collector=sync", "seed=2", "-m"]) is None
    monkeypatch.setattr(wait_policy, "other_running_tasks", lambda: 0)  # free cores
    env: dict[str, str] = {}
    policy = wait_policy.choose(env, argv=["collector=multisync"], torch_loaded=False)
    assert policy == "PASSIVE"
    assert wait_policy.describe(env).endswith("(collector worker processes (collector=multisync))")


def test_spawns_workers_matches_the_collectors():
    assert not wait_policy.spawns_workers("sync", 4)
    assert not wait_policy.spawns_workers("multisync", 1)
    assert wait_policy.spawns_workers("multisync", 2)
    assert wait_policy.spawns_workers("ray", 1)


def test_import_sets_the_policy_before_torch_loads():
    """A fresh interpreter: afst_rl sets a policy, and importing it does not load torch."""
    code = (
        "import os, sys, afst_rl; assert 'torch' not in sys.modules; "
        "print(os.environ['OMP_WAIT_POLICY'])"
    )
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}

    def policy(environ: dict[str, str]) -> str:
        out = subprocess.run(
            [sys.executable, "-c", code], env=environ, capture_output=True, text=True, check=True
        )
        return out.stdout.strip()

    assert policy(env) in ("ACTIVE", "PASSIVE")
    assert policy({**env, "OMP_WAIT_POLICY": "PASSIVE"}) == "PASSIVE"


def test_trainer_warns_when_spinning_beside_its_workers(tmp_path, monkeypatch, capsys):
    from tiny_runs import tiny_config

    from afst_rl.training.run import start_run

    warning = "afst-train: warning: OpenMP threads spin"
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    start_run(tiny_config(tmp_path / "multisync", collector="multisync", workers=2))
    assert warning in capsys.readouterr().err
    start_run(tiny_config(tmp_path / "sync", workers=2))  # in-process: no workers
    assert warning not in capsys.readouterr().err
    monkeypatch.setenv("OMP_WAIT_POLICY", "PASSIVE")
    start_run(tiny_config(tmp_path / "passive", collector="multisync", workers=2))
    assert warning not in capsys.readouterr().err
