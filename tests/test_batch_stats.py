"""afst_rl.training.collect.batch_stats, the outcome metrics every training log shows, against
a hand computation on a small hand-built batch."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from afst_rl import keys
from afst_rl.training.collect import batch_stats

# 3 robots x 4 steps. Per robot and step: (done, arrival, collision, truncated, duration [s],
# episode_reward, decisions). episode_reward and decisions are the running values the env
# and RewardSum write at every step; only those of the steps that end an episode count.
F, T = False, True
STEPS = [
    # robot 0: arrives at step 1 (2 decisions, return 10), collides at step 3 (2, -5)
    [
        (F, F, F, F, 0.5, 3.0, 1),
        (T, T, F, F, 1.5, 10.0, 2),
        (F, F, F, F, 0.25, 99.0, 1),
        (T, F, T, F, 0.75, -5.0, 2),
    ],
    # robot 1: times out at step 2 (3 decisions, return 1); its next episode goes on
    [
        (F, F, F, F, 1.0, -7.0, 1),
        (F, F, F, F, 2.0, -8.0, 2),
        (T, F, F, T, 0.5, 1.0, 3),
        (F, F, F, F, 0.25, 50.0, 1),
    ],
    # robot 2: no episode ends in this batch
    [
        (F, F, F, F, 0.125, 40.0, 5),
        (F, F, F, F, 0.125, 41.0, 6),
        (F, F, F, F, 0.125, 42.0, 7),
        (F, F, F, F, 0.125, 43.0, 8),
    ],
]
# by hand: 3 episodes ended (one arrival, one collision, one timeout)
DURATIONS = [0.5, 1.5, 0.25, 0.75, 1.0, 2.0, 0.5, 0.25, 0.125, 0.125, 0.125, 0.125]
EXPECTED = {
    "mean_duration": sum(DURATIONS) / 12,  # 7.25 / 12 s, over every step, ended or not
    "episodes": 3,
    "success_rate": 1 / 3,
    "collision_rate": 1 / 3,
    "timeout_rate": 1 / 3,
    "episode_return": (10.0 - 5.0 + 1.0) / 3,  # 2.0
    "episode_decisions": (2 + 2 + 3) / 3,
}


def _batch(steps) -> TensorDict:
    """The [N, T] batch of ``steps`` in the collector's layout (entries of "next", [N, T, 1])."""
    columns = list(zip(*[s for robot in steps for s in robot], strict=True))
    n, t = len(steps), len(steps[0])

    def col(i, dtype):
        return torch.tensor(columns[i], dtype=dtype).reshape(n, t, 1)

    nxt = TensorDict(
        {
            keys.DONE: col(0, torch.bool),
            keys.ARRIVAL: col(1, torch.bool),
            keys.COLLISION: col(2, torch.bool),
            keys.TRUNCATED: col(3, torch.bool),
            keys.DURATION: col(4, torch.float32),
            "episode_reward": col(5, torch.float32),
            keys.DECISIONS: col(6, torch.int64),
        },
        batch_size=[n, t],
    )
    return TensorDict({keys.NEXT: nxt}, batch_size=[n, t])


def test_batch_stats_against_a_hand_computation():
    stats = batch_stats(_batch(STEPS))
    assert stats.keys() == EXPECTED.keys()
    assert stats["episodes"] == EXPECTED["episodes"]
    for key, value in EXPECTED.items():
        assert stats[key] == pytest.approx(value, rel=1e-6), key


def test_batch_stats_of_a_flat_batch_are_the_same():
    """The learner may hand it the batch before or after the [N, T] reshape."""
    stats = batch_stats(_batch(STEPS).reshape(-1))
    for key, value in EXPECTED.items():
        assert stats[key] == pytest.approx(value, rel=1e-6), key


def test_batch_stats_without_an_ended_episode():
    """No episode ends: the rates are absent (not 0), the duration is still the mean."""
    stats = batch_stats(_batch(STEPS[2:]))
    assert stats == {"mean_duration": pytest.approx(0.125), "episodes": 0}
