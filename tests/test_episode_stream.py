"""(scenario, seed, index) fixes an episode exactly, through the env's resets too: a reset or a
re-seed gives the identical episode, whatever the batch size, the order of partial resets, or
the blocks in which the env draws and observes episodes ahead."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from afst_rl import keys
from afst_rl.envs import NavigationEnv
from afst_rl.world import PAPER_SCENARIOS, make_scenario

OBS = (keys.LOCAL_MAP, keys.GOAL, keys.POSE, keys.GOAL_WORLD, keys.EPISODE)


def _same(a, b) -> None:
    for key in OBS:
        torch.testing.assert_close(a[key], b[key], atol=0, rtol=0, msg=key)


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_scenario_episode_is_fixed_by_seed_and_index(name):
    """Any access order, fresh instances, and indices on both sides of a block boundary."""
    a, b = make_scenario(name), make_scenario(name)
    block = a.episodes_per_layout
    indices = [0, block - 1, block, 3 * block + 2]
    forward = [a.episode(11, i) for i in indices]
    backward = [b.episode(11, i) for i in reversed(indices)][::-1]
    for ea, eb in zip(forward, backward, strict=True):
        np.testing.assert_array_equal(ea.grid_map.occupancy, eb.grid_map.occupancy)
        np.testing.assert_array_equal(ea.start, eb.start)
        np.testing.assert_array_equal(ea.goal, eb.goal)
    assert forward[0].grid_map is a.episode(11, 1).grid_map  # one layout per block
    assert forward[1].grid_map is not forward[2].grid_map


def test_reset_and_reseed_give_the_identical_episodes():
    env = NavigationEnv("sparse", num_envs=4, seed=5)
    first = env.reset()
    fields = env.field.clearance.clone()
    env.reset()  # the next four episodes
    env.set_seed(5)
    again = env.reset()
    _same(first, again)
    torch.testing.assert_close(env.field.clearance, fields, atol=0, rtol=0)
    _same(first, NavigationEnv("sparse", num_envs=4, seed=5).reset())  # a fresh env
    assert first[keys.EPISODE][:, 0].tolist() == [0, 1, 2, 3]


@pytest.mark.parametrize("name", ["sparse", "spiral"])
def test_partial_resets_follow_the_stream_observed_exactly(name):
    """Robots reset in any pattern take the stream's episodes in order; the observation a reset
    hands out (computed ahead, in a batch) equals the env's own observation of that state."""
    env = NavigationEnv(name, num_envs=5, seed=2)
    scenario = make_scenario(name)
    env.reset()
    gen = torch.Generator().manual_seed(0)
    expected = 5
    for _ in range(12):
        mask = torch.rand(5, 1, generator=gen) < 0.5
        td = env.reset(env.reset().clone().set("_reset", mask))
        idx = mask[:, 0].nonzero()[:, 0]
        want = list(range(expected + 5, expected + 5 + len(idx)))  # after the unmasked reset
        expected += 5 + len(idx)
        assert td[keys.EPISODE][idx, 0].tolist() == want
        for i, index in zip(idx.tolist(), want, strict=True):
            ep = scenario.episode(2, index)
            assert env.current_episode(i).index == index
            np.testing.assert_allclose(td[keys.POSE][i].numpy(), ep.start, atol=1e-6)
            np.testing.assert_array_equal(env.field.clearance[i, 0].numpy(), ep.grid_map.clearance)
        local_map, goal = td[keys.LOCAL_MAP].clone(), td[keys.GOAL].clone()
        env._observe()
        torch.testing.assert_close(env.local_map, local_map, atol=0, rtol=0)
        torch.testing.assert_close(env.goal_local, goal, atol=0, rtol=0)


def test_episode_does_not_depend_on_the_batch_size():
    """Stream index k is the same episode, with the same first observation, for 1 or 7 robots."""
    one = NavigationEnv("hybrid", num_envs=1, seed=9)
    many = NavigationEnv("hybrid", num_envs=7, seed=9).reset()
    for k in range(7):
        td = one.reset()
        for key in OBS:
            torch.testing.assert_close(td[key][0], many[key][k], atol=0, rtol=0, msg=key)


def test_distance_field_is_canonical():
    """The distance field is the root of a whole number of squared cells, exactly as float32
    rounds it, so two computations of one map agree to the bit (OpenCV alone may not)."""
    for ep in make_scenario("hybrid").episodes(3, 16)[::8]:
        cells = ep.grid_map.distance.astype(np.float64) / ep.grid_map.resolution
        squares = np.rint(cells**2)
        np.testing.assert_allclose(cells**2, squares, atol=1e-3)
        want = (np.sqrt(squares).astype(np.float32) * np.float32(ep.grid_map.resolution)).astype(
            np.float32
        )
        np.testing.assert_array_equal(ep.grid_map.distance, want)


def _stream_hash(env: NavigationEnv, episodes: int, reseed_at: int | None = None) -> str:
    """SHA-256 over the first observations, poses, goals, indices and clearance fields of the
    ``episodes`` episodes that full resets hand out, with an optional re-seed (seed 5) part way."""
    import hashlib

    digest = hashlib.sha256()
    seen = 0
    td = env.reset()
    while seen < episodes:
        for key in OBS:
            digest.update(td[key].numpy().tobytes())
        for ep in env.episodes:
            digest.update(np.ascontiguousarray(ep.grid_map.clearance).tobytes())
        seen += env.num_envs
        if reseed_at is not None and seen == reseed_at:
            env.set_seed(5)
        td = env.reset()
    return digest.hexdigest()


@pytest.mark.parametrize("name", ["sparse", "spiral"])
def test_episode_worker_thread_gives_the_inline_episodes(name):
    """100 episodes (and 100 more after a re-seed, which drops the worker's outdated block) are
    the same, bit for bit, whether the next block is drawn in the worker thread or inline."""
    inline = NavigationEnv(name, num_envs=20, seed=3, draw_in_thread=False)
    worker = NavigationEnv(name, num_envs=20, seed=3, draw_in_thread=True)
    assert _stream_hash(inline, 100, reseed_at=60) == _stream_hash(worker, 100, reseed_at=60)
    assert inline._pending is None and worker._pending is not None  # the worker did draw ahead
    assert worker._drawer is not None and inline._drawer is None
