"""quadenv/Track-v0: the checkers, the vector env as N single envs, the reference it observes, and
the paper's integrated PD with feed-forward (the baseline) following it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quadenv  # noqa: F401  (registers the envs)
from quadenv.baselines import TrackPolicy
from quadenv.tasks.track import TrackTask

ENV_ID = "quadenv/Track-v0"


@pytest.mark.parametrize("mode", ["thrust_torque", "rotor_speeds", "thrust_rates"])
def test_gymnasium_checker(mode):
    check_env(gym.make(ENV_ID, action_mode=mode).unwrapped, skip_render_check=True)


def test_sb3_checker():
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(gym.make(ENV_ID), warn=False)


def test_observation_is_the_reference_relative_to_the_vehicle():
    env = gym.make(ENV_ID)
    task: TrackTask = env.unwrapped.task
    layout = env.unwrapped.observation_layout
    obs, info = env.reset(seed=4)
    rng = np.random.default_rng(0)
    dt = env.unwrapped.dt
    for k in range(1, 120):
        obs, *_, info = env.step(rng.uniform(-0.2, 0.2, 4).astype(np.float32))
        state, points = info["state"], env.unwrapped._batch.goals[0, : task.max_points]
        ref = task.reference(k * dt, points)
        np.testing.assert_allclose(obs[layout["position_error"]], ref[0:3] - state[0:3], atol=1e-6)
        np.testing.assert_allclose(obs[layout["velocity_error"]], ref[3:6] - state[6:9], atol=1e-6)
        np.testing.assert_allclose(obs[layout["reference_acceleration"]], ref[6:9], atol=1e-6)
        ahead = [task.reference(k * dt + tau, points)[0:3] - state[0:3] for tau in task.lookahead]
        np.testing.assert_allclose(obs[layout["lookahead_error"]], np.ravel(ahead), atol=1e-6)
        error = np.linalg.norm(ref[0:3] - state[0:3])
        assert info["reward_terms"]["tracking"] == pytest.approx(-0.5 * error, rel=1e-6, abs=1e-9)
    assert set(info["reward_terms"]) == set(task.reward_terms)


@pytest.mark.parametrize("trajectory", ["course", "random"])
def test_vector_env_is_n_single_envs(trajectory):
    n, seed = 6, 21
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=40, trajectory=trajectory)  # fmt: skip
    singles = [gym.make(ENV_ID, max_episode_steps=40, trajectory=trajectory) for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    expected = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(expected))
    rng = np.random.default_rng(1)
    for _ in range(100):
        actions = rng.uniform(-0.6, 0.6, (n, 4)).astype(np.float32)
        obs, rewards, terminated, truncated, _ = venv.step(actions)
        for i, e in enumerate(singles):
            if getattr(e, "_done", False):  # NEXT_STEP: the vector env resets it in this step
                o, _ = e.reset()
                e._done = False
                np.testing.assert_array_equal(obs[i], o)
                continue
            o, r, te, tr, _ = e.step(actions[i])
            np.testing.assert_array_equal(obs[i], o)
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
            e._done = te or tr


def test_random_trajectory_differs_per_episode_and_stays_reproducible():
    env = gym.make(ENV_ID, trajectory="random")
    env.reset(seed=3)
    first = env.unwrapped._batch.goals[0].copy()
    env.reset()
    assert not np.array_equal(first, env.unwrapped._batch.goals[0])
    env.reset(seed=3)
    np.testing.assert_array_equal(first, env.unwrapped._batch.goals[0])


def test_baseline_follows_the_default_reference():
    """The integrated PD with feed-forward over the whole default course (24 s and the hold),
    from the perturbed start: the RMS position error stays below 30 mm (about 21 mm measured,
    most of it the first second's recovery from the start's offset) and below 5 mm after it."""
    env = gym.make(ENV_ID)
    policy = TrackPolicy(env.unwrapped)
    obs, _ = env.reset(seed=0)
    errors = []
    for _ in range(env.spec.max_episode_steps):
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        errors.append(np.linalg.norm(obs[0:3]))
        assert not terminated
        if truncated:
            break
    errors = np.array(errors)
    assert len(errors) == 2500
    assert np.sqrt(np.mean(errors**2)) < 0.03
    assert np.sqrt(np.mean(errors[200:] ** 2)) < 0.005


def test_reference_table_gives_the_computed_reference_bit_for_bit():
    """A batch that flies one reference reads it from a table built at construction; without the
    table (as for a course drawn per episode) the kernel computes it: the same numbers."""
    from quadenv.tasks.track import CONFIG

    tabled, computed = gym.make(ENV_ID), gym.make(ENV_ID)
    computed.unwrapped._batch.fconf[CONFIG.at.table_rows] = 0.0
    assert tabled.unwrapped._batch.fconf[CONFIG.at.table_rows] > 2500
    a, _ = tabled.reset(seed=5)
    b, _ = computed.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(2)
    for _ in range(300):
        action = rng.uniform(-0.1, 0.1, 4).astype(np.float32)
        a, ra, *_ = tabled.step(action)
        b, rb, *_ = computed.step(action)
        np.testing.assert_array_equal(a, b)
        assert ra == rb
