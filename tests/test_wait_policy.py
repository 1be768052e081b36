"""The OpenMP wait policy chosen at import: spin on free cores, passive beside another task."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from afst_rl import wait_policy


def test_decide():
    assert wait_policy.decide(0)[0] == "ACTIVE"
    assert wait_policy.decide(1) == ("PASSIVE", "1 other task(s) were running at start-up")
    assert wait_policy.decide(3)[0] == "PASSIVE"
    assert wait_policy.decide(None)[0] == "PASSIVE"  # unknown: the safe choice


def test_choose_keeps_a_policy_already_set(monkeypatch):
    monkeypatch.setattr(wait_policy, "other_running_tasks", lambda: 0)
    env = {"OMP_WAIT_POLICY": "PASSIVE"}
    assert wait_policy.choose(env) == "PASSIVE"
    assert env["OMP_WAIT_POLICY"] == "PASSIVE"
    assert "OpenMP threads wait passively (OMP_WAIT_POLICY was set)" == wait_policy.describe(env)


def test_choose_sets_from_the_running_tasks(monkeypatch):
    for others, policy, word in ((0, "ACTIVE", "spin"), (2, "PASSIVE", "wait passively")):
        monkeypatch.setattr(wait_policy, "other_running_tasks", lambda n=others: n)
        env: dict[str, str] = {}
        assert wait_policy.choose(env) == policy
        assert env["OMP_WAIT_POLICY"] == policy
        assert wait_policy.describe(env).startswith(f"OpenMP threads {word} (")


def test_other_running_tasks_sees_a_busy_process():
    """A child spinning on the CPU is counted; /proc/stat's count excludes the reader itself."""
    if wait_policy.other_running_tasks(samples=1) is None:  # pragma: no cover - not Linux
        return
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        seen = max(wait_policy.other_running_tasks(samples=5) for _ in range(3))
    finally:
        busy.kill()
        busy.wait()
    assert seen >= 1


def _policy_in_fresh_interpreter(env: dict[str, str]) -> str:
    code = "import os, afst_rl, torch; print(os.environ['OMP_WAIT_POLICY'])"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def test_import_sets_the_policy_for_torch():
    """A fresh interpreter importing afst_rl has a policy set before torch loads libgomp."""
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _policy_in_fresh_interpreter(env) in ("ACTIVE", "PASSIVE")
    assert _policy_in_fresh_interpreter({**env, "OMP_WAIT_POLICY": "PASSIVE"}) == "PASSIVE"


def test_worker_processes_on_the_command_line_wait_passively(monkeypatch):
    requested = wait_policy.worker_processes_requested
    assert requested(["seed=0", "collector=multisync"]) == "collector=multisync"
    assert requested(["+collector=ray"]) == "+collector=ray"
    assert requested(["collector=sync,multisync"]) == "collector=sync,multisync"  # a sweep
    assert requested(["workers=3"]) == "workers=3"
    assert requested(["workers=1", "collector=sync", "seed=2", "-m"]) is None
    assert requested(["workers=x", "threads=4"]) is None
    monkeypatch.setattr(wait_policy, "other_running_tasks", lambda: 0)  # free cores
    env: dict[str, str] = {}
    assert wait_policy.choose(env, argv=["collector=multisync"]) == "PASSIVE"
    assert "(collector worker processes (collector=multisync))" in wait_policy.describe(env)


def test_trainer_warns_when_spinning_beside_its_workers(tmp_path, monkeypatch, capsys):
    from tiny_runs import tiny_config

    from afst_rl.training.run import start_run

    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    start_run(tiny_config(tmp_path / "two", workers=2))
    assert "OMP_WAIT_POLICY=PASSIVE" in capsys.readouterr().err
    start_run(tiny_config(tmp_path / "one"))
    assert "warning" not in capsys.readouterr().err
    monkeypatch.setenv("OMP_WAIT_POLICY", "PASSIVE")
    start_run(tiny_config(tmp_path / "passive", workers=2))
    assert "warning" not in capsys.readouterr().err
