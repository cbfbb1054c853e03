"""The SB3 VecEnv adapter behaves like SB3's DummyVecEnv over single envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import quadenv  # noqa: F401
from quadenv.train.sb3_vec_env import QuadSB3VecEnv


def test_matches_dummy_vec_env_through_episode_ends():
    kwargs = {"max_episode_steps": 25}
    ours = QuadSB3VecEnv("quadenv/Checkpoint-v0", num_envs=3, seed=3, **kwargs)
    theirs = DummyVecEnv([lambda: gym.make("quadenv/Checkpoint-v0", **kwargs) for _ in range(3)])
    theirs.seed(3)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(80):
        act = rng.uniform(-0.5, 0.5, (3, 4)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(act)
        o2, r2, d2, i2 = theirs.step(act)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_allclose(r1, r2, rtol=1e-6)
        np.testing.assert_array_equal(d1, d2)
        for a, b, done in zip(i1, i2, d1):
            if done:
                ended += 1
                np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
                assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
                assert a["is_success"] == b["is_success"]
    assert ended >= 3


def test_ppo_runs_on_the_adapter():
    from stable_baselines3 import PPO

    env = VecMonitor(QuadSB3VecEnv("quadenv/Hover-v0", num_envs=4, seed=0, max_episode_steps=20))
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (4, 4)


def test_rejects_next_step_vector_env():
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2).unwrapped
    with pytest.raises(ValueError, match="SAME_STEP"):
        QuadSB3VecEnv(venv)


def make_hover():
    return gym.make("quadenv/Hover-v0", max_episode_steps=10)


def test_subproc_vec_env_runs_the_envs_in_other_processes():
    """The env constructors pickle to fresh worker processes (spawn) and the envs step there."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    workers = SubprocVecEnv([make_hover, make_hover], start_method="spawn")
    local = DummyVecEnv([make_hover, make_hover])
    try:
        workers.seed(7)
        local.seed(7)
        np.testing.assert_array_equal(workers.reset(), local.reset())
        act = np.full((2, 4), 0.1, dtype=np.float32)
        for _ in range(12):
            o1, r1, d1, _ = workers.step(act)
            o2, r2, d2, _ = local.step(act)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(d1, d2)
    finally:
        workers.close()
