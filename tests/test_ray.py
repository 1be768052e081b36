"""collector=ray for real: a local Ray cluster, torchrl's RayCollector with two remote
collectors, two epochs of AFST. Both collectors contribute frames, and the weights of each
update reach both of them. (About 15 s, most of it starting Ray.)"""

from __future__ import annotations

import numpy as np
import pytest
import ray
import torch
from tiny_runs import tiny_config

from afst_rl import keys
from afst_rl.training import loop
from afst_rl.training.collect import RayCollection
from afst_rl.training.train import train
from afst_rl.world import make_scenario


@pytest.fixture
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _state(module) -> dict:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def test_ray_collector_trains_afst_on_two_remote_collectors(tmp_path, monkeypatch, local_ray):
    seen: dict = {"batches": [], "remote_after_update": []}
    real = loop.make_collector

    def spy(cfg, actor, total_frames):
        collector = real(cfg, actor, total_frames)
        assert isinstance(collector, RayCollection)
        seen["initial"] = _state(actor)
        seen["actor"] = actor
        update = collector.update_policy_weights_
        batches = collector.collector.iterator

        def update_policy_weights_():
            update()
            remote = collector.get_distant_attr("policy")  # the remote collectors' policies
            seen["remote_after_update"].append(([_state(p) for p in remote], _state(actor)))

        def iterator():
            for data in batches():
                seen["batches"].append(data.clone())
                yield data

        collector.update_policy_weights_ = update_policy_weights_
        collector.collector.iterator = iterator
        return collector

    monkeypatch.setattr(loop, "make_collector", spy)
    cfg = tiny_config(tmp_path / "run", collector="ray", workers=2, num_envs=4)
    result = train(cfg)
    assert (result["epoch"], result["frames"]) == (2, 128)

    # both remote collectors contributed: each batch stacks [collector, robot, time], 32 frames
    # each, and collector w's robots drive the episodes of its own seed (1000 * seed + w)
    assert len(seen["batches"]) == 2
    scenario = make_scenario("sparse")
    for data in seen["batches"]:
        assert data.batch_size[:2] == (2, 4) and data[0].numel() == data[1].numel() == 32
    first = seen["batches"][0]
    for w in range(2):
        starts = first[w, :, 0][keys.POSE]
        expected = torch.from_numpy(np.stack([scenario.episode(w, i).start for i in range(4)]))
        expected = expected.float()
        torch.testing.assert_close(starts, expected)

    # after each update, both remote policies hold the learner's new weights
    assert len(seen["remote_after_update"]) == 2
    for remote, learner in seen["remote_after_update"]:
        assert len(remote) == 2
        assert any(not torch.equal(learner[k], seen["initial"][k]) for k in learner)
        for state in remote:
            assert state.keys() == learner.keys()
            for k in learner:
                torch.testing.assert_close(state[k], learner[k], rtol=0, atol=0)
