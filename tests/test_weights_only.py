"""Checkpoints without the optimisers' states (afst_rl.checkpoint.weights_only, the snapshots
of snapshot_every=N): they evaluate and start runs like the full checkpoint; a resume is
refused; a resume to an earlier epoch removes the snapshots after it."""

from __future__ import annotations

import torch
from tiny_runs import TINY_ARGS

from afst_rl.checkpoint import load_checkpoint, save_checkpoint, weights_only
from afst_rl.evaluation.policies import load_learned
from afst_rl.training.factory import make_env
from afst_rl.world import make_scenario

TINY = [*TINY_ARGS, "total_frames=64"]


def test_weights_only_checkpoint_acts_alike_starts_runs_and_refuses_resume(tmp_path, cli):
    run = tmp_path / "run"
    rc, _, err = cli(*TINY, f"hydra.run.dir={run}")
    assert rc == 0, err
    full = load_checkpoint(run / "last.pt")
    assert {"policy_opt", "value_opt"} <= set(full)
    light = tmp_path / "light.pt"
    save_checkpoint(light, weights_only(full))
    stored = load_checkpoint(light)
    assert not [k for k in stored if k.endswith("_opt")] and stored["weights_only"] is True
    assert light.stat().st_size < (run / "last.pt").stat().st_size
    for k, v in full["policy"].items():
        torch.testing.assert_close(stored["policy"][k], v, atol=0, rtol=0)

    # the same policy: the same actions on the same observations
    a, b = load_learned(run / "last.pt"), load_learned(light)
    obs = make_env(make_scenario("sparse"), num_envs=4, seed=3, action=a.action).reset()
    with torch.no_grad():
        torch.testing.assert_close(
            a.policy(obs.clone())["action"], b.policy(obs.clone())["action"], atol=0, rtol=0
        )

    rc, _, err = cli(*TINY, f"resume={light}", f"hydra.run.dir={tmp_path / 'r'}")
    assert rc != 0 and "holds the weights only" in err and f"init_from={light}" in err

    rc, _, err = cli(*TINY, f"init_from={light}", f"hydra.run.dir={tmp_path / 'fine'}")
    assert rc == 0, err


def test_snapshots_every_n_epochs_are_weights_only_and_a_resume_can_start_them(tmp_path, cli):
    """snapshot_every=2 over 4 epochs keeps epochs 2 and 4; the last is last.pt's policy. A
    resume that turns snapshots on keeps them from then on."""
    run = tmp_path / "run"
    args = [*TINY_ARGS, "total_frames=256", f"hydra.run.dir={run}"]
    rc, _, err = cli(*args, "snapshot_every=2")
    assert rc == 0, err
    snaps = sorted((run / "snapshots").glob("*.pt"))
    assert [p.name for p in snaps] == ["epoch_00002.pt", "epoch_00004.pt"]
    last = load_checkpoint(run / "last.pt")
    for path, epoch in zip(snaps, (2, 4), strict=True):
        snap = load_checkpoint(path)
        assert snap["weights_only"] and "policy_opt" not in snap
        assert snap["counters"]["epoch"] == epoch and snap["counters"]["frames"] == 64 * epoch
    for k, v in last["policy"].items():
        torch.testing.assert_close(load_checkpoint(snaps[-1])["policy"][k], v, atol=0, rtol=0)

    plain = tmp_path / "plain"
    rc, _, err = cli(*TINY_ARGS, "total_frames=128", f"hydra.run.dir={plain}")
    assert rc == 0, err
    assert not (plain / "snapshots").exists()  # off by default
    rc, _, err = cli(f"resume={plain / 'last.pt'}", "total_frames=192", "snapshot_every=3")
    assert rc == 0, err
    assert [p.name for p in (plain / "snapshots").glob("*.pt")] == ["epoch_00003.pt"]


def test_a_resume_to_an_earlier_epoch_retrains_the_snapshots_after_it(tmp_path, cli):
    run = tmp_path / "run"
    args = [*TINY_ARGS, "snapshot_every=1", f"hydra.run.dir={run}"]
    rc, _, err = cli(*args, "total_frames=128")
    assert rc == 0, err
    (run / "epoch2.pt").write_bytes((run / "last.pt").read_bytes())  # a checkpoint at epoch 2
    rc, _, err = cli(f"resume={run / 'last.pt'}", "total_frames=256")
    assert rc == 0, err
    old = load_checkpoint(run / "snapshots" / "epoch_00004.pt")["counters"]["wall_time"]
    rc, out, err = cli(f"resume={run / 'epoch2.pt'}", "total_frames=192")
    assert rc == 0, err
    assert "epoch_00003.pt, a snapshot after the resumed epoch" in out
    assert "epoch_00004.pt, a snapshot after the resumed epoch" in out
    names = sorted(p.name for p in (run / "snapshots").glob("*.pt"))
    assert names == ["epoch_00001.pt", "epoch_00002.pt", "epoch_00003.pt"]  # 3 trained anew
    retrained = load_checkpoint(run / "snapshots" / "epoch_00003.pt")["counters"]
    assert retrained["frames"] == 192 and old > 0
