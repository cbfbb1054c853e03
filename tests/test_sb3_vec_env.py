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


# Side by side with DummyVecEnv over N single envs -------------------------------------------------
WINDY = {"wind_velocity": (0.5, -0.2, 0.0), "gust_std": 0.3}


def assert_infos_equal(ours, theirs):
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        assert sorted(a) == sorted(b), (sorted(a), sorted(b))
        for key in a:
            np.testing.assert_equal(a[key], b[key], err_msg=key)
            assert type(a[key]) is type(b[key]) or isinstance(a[key], np.ndarray), key


def pair(env_id, n, **kwargs):
    ours = QuadSB3VecEnv(env_id, num_envs=n, **kwargs)
    theirs = DummyVecEnv([lambda: gym.make(env_id, **kwargs) for _ in range(n)])
    return ours, theirs


def step_both(ours, theirs, actions):
    o1, r1, d1, i1 = ours.step(actions)
    o2, r2, d2, i2 = theirs.step(actions)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert r1.dtype == r2.dtype and d1.dtype == d2.dtype
    np.testing.assert_array_equal(d1, d2)
    assert_infos_equal(i1, i2)
    assert_infos_equal(ours.reset_infos, theirs.reset_infos)
    return d1


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("quadenv/Hover-v0", {"disturbances": WINDY, "max_episode_steps": 30}),
        ("quadenv/Checkpoint-v0", {"max_episode_steps": 40}),
        ("quadenv/Checkpoint-v0", {"layout": "random", "max_episode_steps": 25}),
    ],
)
def test_steps_infos_and_reset_infos_equal_dummy_vec_env(env_id, kwargs):
    ours, theirs = pair(env_id, 3, **kwargs)
    for v in (ours, theirs):
        v.seed(11)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    assert_infos_equal(ours.reset_infos, theirs.reset_infos)
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(90):
        ended += step_both(ours, theirs, rng.uniform(-1, 1, (3, 4)).astype(np.float32)).sum()
    assert ended >= 4


def test_set_options_and_seeds_equal_dummy_vec_env():
    ours, theirs = pair("quadenv/Hover-v0", 3, max_episode_steps=20)
    state = np.zeros(12)
    state[0:3] = (0.5, 0.0, 1.2)
    for options in ({"state": state}, [{}, {"target": (1.0, 1.0, 2.0)}, {"state": state}]):
        for v in (ours, theirs):
            v.seed(5)
            v.set_options(options)
        np.testing.assert_array_equal(ours.reset(), theirs.reset())
        assert_infos_equal(ours.reset_infos, theirs.reset_infos)
        for _ in range(3):
            step_both(ours, theirs, np.full((3, 4), 0.05, np.float32))
    # seeds and options are used once: the next reset draws on
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    step_both(ours, theirs, np.full((3, 4), 0.05, np.float32))


def test_env_method_reset_with_indices_equals_dummy_vec_env():
    ours, theirs = pair("quadenv/Checkpoint-v0", 3, max_episode_steps=30)
    for v in (ours, theirs):
        v.seed(2)
        v.reset()
    act = np.full((3, 4), 0.1, np.float32)
    for _ in range(4):
        step_both(ours, theirs, act)
    for kwargs in ({"indices": [0]}, {"indices": [0, 2], "seed": 9}, {"indices": 1}):
        r1 = ours.env_method("reset", **kwargs)
        r2 = theirs.env_method("reset", **kwargs)
        assert len(r1) == len(r2)
        for (o1, i1), (o2, i2) in zip(r1, r2):
            np.testing.assert_array_equal(o1, o2)
            assert_infos_equal([i1], [i2])
        for _ in range(3):
            step_both(ours, theirs, act)


def test_get_attr_and_set_attr_equal_dummy_vec_env():
    ours, theirs = pair("quadenv/Hover-v0", 3, disturbances={"mass_range": 0.2})
    for v in (ours, theirs):
        v.seed(0)
        v.reset()
    for name in ("dt", "action_mode", "params", "observation_layout", "render_mode"):
        assert ours.get_attr(name) == theirs.get_attr(name), name
    for name in ("state", "vehicle_params"):
        np.testing.assert_equal(ours.get_attr(name, [2, 0]), theirs.get_attr(name, [2, 0]))
    assert ours.get_attr("np_random", 1)[0].random() == theirs.get_attr("np_random", 1)[0].random()
    for v in (ours, theirs):
        v.set_attr("my_tag", "b", indices=[1])
    assert ours.get_attr("my_tag", 1) == theirs.get_attr("my_tag", 1) == ["b"]
    assert ours.env_method("get_wrapper_attr", "my_tag", indices=[1]) == ["b"]
    for v in (ours, theirs):
        with pytest.raises(AttributeError):
            v.get_attr("my_tag", 0)
    with pytest.raises(AttributeError, match="per env"):
        ours.env_method("step", np.zeros(4))


@pytest.mark.parametrize("shape", [(12,), (3, 2, 2), (4, 3), (3, 5), (2, 4)])
def test_wrongly_shaped_actions_are_refused(shape):
    ours = QuadSB3VecEnv("quadenv/Hover-v0", num_envs=3, seed=0)
    ours.reset()
    before = ours.get_attr("state")
    with pytest.raises(ValueError, match=r"shape \(3, 4\)"):
        ours.step(np.zeros(shape, np.float32))
    np.testing.assert_equal(ours.get_attr("state"), before)


@pytest.mark.parametrize("kwargs", [{}, {"max_episode_steps": 30}])
def test_env_is_wrapped_answers_as_dummy_vec_env(kwargs):
    from gymnasium.wrappers import (
        OrderEnforcing,
        PassiveEnvChecker,
        RecordEpisodeStatistics,
        TimeLimit,  # fmt: skip
    )
    from stable_baselines3.common.monitor import Monitor

    ours, theirs = pair("quadenv/Hover-v0", 2, **kwargs)
    for wrapper in (TimeLimit, OrderEnforcing, PassiveEnvChecker, gym.Wrapper, Monitor,
                    RecordEpisodeStatistics):  # fmt: skip
        assert ours.env_is_wrapped(wrapper) == theirs.env_is_wrapped(wrapper), wrapper
        assert ours.env_is_wrapped(wrapper, indices=[1]) == theirs.env_is_wrapped(wrapper, [1])
    assert ours.env_is_wrapped(TimeLimit) == [True, True]  # the registered time limit
    assert ours.env_is_wrapped(Monitor) == [False, False]


def test_env_is_wrapped_without_a_spec_reports_only_the_time_limit():
    from gymnasium.vector import AutoresetMode
    from gymnasium.wrappers import OrderEnforcing, TimeLimit

    from quadenv.envs import HoverVectorEnv

    for steps, limited in ((None, False), (50, True)):
        venv = HoverVectorEnv(num_envs=2, max_episode_steps=steps,
                              autoreset_mode=AutoresetMode.SAME_STEP)  # fmt: skip
        ours = QuadSB3VecEnv(venv)
        assert ours.env_is_wrapped(TimeLimit) == [limited, limited]
        assert ours.env_is_wrapped(OrderEnforcing) == [False, False]
