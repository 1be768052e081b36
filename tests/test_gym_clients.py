"""Real clients of the gymnasium views: SB3 PPO, RecordEpisodeStatistics, the native vector env
against SyncVectorEnv, and the CleanRL-style PPO loop."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv

from afst_rl import keys
from afst_rl.envs import GYM_ID
from afst_rl.envs.vector_env import NavigationVectorEnv

INFO_TYPES = {
    "duration": float,
    "collision": bool,
    "arrival": bool,
    "is_success": bool,
    "path_length": float,
    "sim_time": float,
    "decisions": int,
    "episode_index": int,
}


def random_actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform([0.0, -0.9, 0.0], [0.6, 0.9, 1.5], size=(n, 3)).astype(np.float32)


# ------------------------------------------------------------------------------ single env


def test_info_follows_gymnasium_and_sb3_conventions():
    env = gymnasium.make(GYM_ID)
    _, info = env.reset(seed=0)
    _, _, _, _, info2 = env.step(np.array([0.3, 0.2, 0.4], np.float32))
    for i in (info, info2):
        assert "episode" not in i  # gymnasium's RecordEpisodeStatistics and SB3's Monitor own it
        assert set(i) == set(INFO_TYPES) | {keys.POSE}
        for k, t in INFO_TYPES.items():
            assert type(i[k]) is t, (k, type(i[k]))
        assert i[keys.POSE].shape == (3,) and i[keys.POSE].dtype == np.float32
    assert info["episode_index"] == 0 and info["duration"] == 0.0
    assert info2["duration"] == pytest.approx(0.4) and info2["decisions"] == 1
    assert info2["is_success"] == info2["arrival"]


def test_record_episode_statistics_single_env():
    env = gymnasium.wrappers.RecordEpisodeStatistics(gymnasium.make(GYM_ID, max_decisions=3))
    env.reset(seed=0)
    for _ in range(3):
        *_, terminated, truncated, info = env.step(np.array([0.0, 0.5, 0.2], np.float32))
    assert truncated and not terminated
    assert set(info["episode"]) == {"r", "l", "t"} and info["episode"]["l"] == 3
    assert info["episode_index"] == 0


@pytest.mark.parametrize("record_stats", [False, True])
def test_sb3_ppo_trains_two_rollouts(record_stats):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make(GYM_ID, max_decisions=20)  # episodes end inside each rollout
    sb3_check_env(env.unwrapped, warn=False)
    if record_stats:
        env = gymnasium.wrappers.RecordEpisodeStatistics(env)
    model = PPO(
        "MultiInputPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu"
    )
    model.learn(128)  # dumps its rollout logs (ep_info["r"]) after each of the 2 rollouts
    assert model.num_timesteps == 128
    assert len(model.ep_info_buffer) >= 4
    assert all({"r", "l", "t"} <= set(ep) for ep in model.ep_info_buffer)
    assert len(model.ep_success_buffer) == len(model.ep_info_buffer)  # from "is_success"


# ------------------------------------------------------------------------------ vector env


def test_make_vec_returns_native_vector_env():
    env = gymnasium.make_vec(GYM_ID, num_envs=3, scenario="dense")
    assert isinstance(env, NavigationVectorEnv) and isinstance(env, VectorEnv)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.core.batch_size == (3,)
    assert env.observation_space[keys.LOCAL_MAP].shape == (3, 1, 48, 48)
    assert env.action_space.shape == (3, 3)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["_episode_index"].all() and "episode" not in info
    sync = gymnasium.make_vec(GYM_ID, num_envs=3, vectorization_mode="sync")
    assert isinstance(sync, SyncVectorEnv)
    assert sync.single_observation_space == env.single_observation_space
    assert sync.single_action_space == env.single_action_space


def assert_same(native, sync, what: str) -> None:
    assert set(native) == set(sync), what
    for k in native:
        np.testing.assert_array_equal(native[k], sync[k], err_msg=f"{what}: {k}")


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(scenario="sparse", max_decisions=6),
        dict(scenario="dense", mode="mode2", max_decisions=5),
    ],
)
def test_vector_env_equals_single_envs(kwargs):
    """Same seeds and actions: identical observations, rewards, dones, infos and autoresets."""
    n = 4
    native = gymnasium.make_vec(GYM_ID, num_envs=n, **kwargs)
    sync = gymnasium.make_vec(GYM_ID, num_envs=n, vectorization_mode="sync", **kwargs)
    obs_n, info_n = native.reset(seed=11)
    obs_s, info_s = sync.reset(seed=11)
    assert_same(obs_n, obs_s, "reset obs")
    assert_same(info_n, info_s, "reset info")
    rng = np.random.default_rng(0)
    ended = np.zeros(n, dtype=bool)
    autoresets = 0
    for t in range(20):
        a = random_actions(rng, n)
        obs_n, r_n, term_n, trunc_n, info_n = native.step(a)
        obs_s, r_s, term_s, trunc_s, info_s = sync.step(a)
        assert_same(obs_n, obs_s, f"step {t} obs")
        assert_same(info_n, info_s, f"step {t} info")
        np.testing.assert_array_equal(r_n, r_s)
        np.testing.assert_array_equal(term_n, term_s)
        np.testing.assert_array_equal(trunc_n, trunc_s)
        # NEXT_STEP autoreset: the step after an episode ends is a reset with reward 0
        assert (r_n[ended] == 0).all() and (info_n["decisions"][ended] == 0).all()
        autoresets += ended.sum()
        ended = term_n | trunc_n
    assert autoresets >= n  # every robot was reset at least once
    assert (info_n["episode_index"] >= 1).all()


def test_vector_env_seeds_and_reset_mask():
    n = 3
    env = NavigationVectorEnv(num_envs=n, max_decisions=5)
    singles = [gymnasium.make(GYM_ID, max_decisions=5) for _ in range(n)]
    obs, _ = env.reset(seed=[7, None, 9])  # None: robot 1 goes on with its stream (seed 0 + 1)
    for i, s in zip(range(n), (7, 1, 9), strict=True):
        single_obs, _ = singles[i].reset(seed=s)
        np.testing.assert_array_equal(obs[keys.GOAL][i], single_obs[keys.GOAL])
    mask = np.array([False, True, False])
    obs2, info = env.reset(options={"reset_mask": mask})
    single_obs, _ = singles[1].reset()  # next episode of its stream
    np.testing.assert_array_equal(obs2[keys.GOAL][1], single_obs[keys.GOAL])
    np.testing.assert_array_equal(obs2[keys.LOCAL_MAP][[0, 2]], obs[keys.LOCAL_MAP][[0, 2]])
    np.testing.assert_array_equal(info["_episode_index"], mask)
    assert info["episode_index"][1] == 1
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.zeros(n, dtype=bool)})
    with pytest.raises(ValueError, match="3 entries"):
        env.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        env.step(np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match="render a single env"):
        NavigationVectorEnv(num_envs=2, render_mode="rgb_array")


def test_vector_record_episode_statistics():
    env = gymnasium.wrappers.vector.RecordEpisodeStatistics(
        gymnasium.make_vec(GYM_ID, num_envs=2, max_decisions=3)
    )
    env.reset(seed=0)
    for _ in range(3):
        *_, info = env.step(np.tile(np.array([0.0, 0.5, 0.2], np.float32), (2, 1)))
    assert info["_episode"].all()
    np.testing.assert_array_equal(info["episode"]["l"], [3, 3])
    assert torch.is_tensor(env.unwrapped.core.pose)


def test_cleanrl_ppo_loop_runs(monkeypatch):
    """experiments/cleanrl_ppo.py, a tiny budget: 2 PPO iterations on the native vector env."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).parents[1] / "experiments" / "cleanrl_ppo.py"
    spec = importlib.util.spec_from_file_location("cleanrl_ppo", path)
    cleanrl_ppo = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "cleanrl_ppo", cleanrl_ppo)  # its dataclass looks it up
    spec.loader.exec_module(cleanrl_ppo)
    args = cleanrl_ppo.parse_args(
        "--total-timesteps 128 --num-envs 4 --num-steps 16 --num-minibatches 2 "
        "--update-epochs 1".split()
    )
    stats = cleanrl_ppo.train(args)
    assert stats["iteration"] == 2 and stats["global_step"] == 128
    assert np.isfinite([stats["pg_loss"], stats["v_loss"], stats["approx_kl"]]).all()
