"""The action history (``action_history=K``): the observation ends with the last K actions as
given, the latest first, the hover action before an episode's first step; it changes nothing
else, and the vector env's rows are the single env's."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv.sim.rows import MAX_ACTION_HISTORY

T = 30  # steps per episode compared


def given_actions(seed=0, steps=T, scale=1.3):
    """Actions that reach beyond the action space, so that clipping shows."""
    return np.random.default_rng(seed).uniform(-scale, scale, (steps, 4)).astype(np.float32)


def expected_history(sequence: np.ndarray, t: int, k: int, hover: np.ndarray) -> np.ndarray:
    """The last k actions after step t (t = 0: at the reset), clipped, the latest first, the hover
    action before the first step."""
    clipped = np.clip(sequence, -1.0, 1.0)
    rows = [clipped[t - 1 - b] if t - 1 - b >= 0 else hover for b in range(k)]
    return np.concatenate(rows)


@pytest.mark.parametrize("mode", ["rotor_speeds", "thrust_torque", "thrust_rates"])
@pytest.mark.parametrize("k", [2, 5, 40])
def test_the_observation_ends_with_the_last_k_actions_latest_first(mode, k, fly, hover_action):
    sequence = given_actions(scale=0.3 if mode == "rotor_speeds" else 1.3)
    obs, states, layout, _ = fly(sequence, action_mode=mode, action_history=k)
    plain, plain_states, plain_layout, _ = fly(sequence, action_mode=mode)
    base = max(s.stop for s in plain_layout.values())
    assert obs.shape[1] == base + 4 * k
    assert layout["last_action"] == slice(base, base + 4)
    assert layout["action_history"] == slice(base + 4, base + 4 * k)
    hover = hover_action(mode)
    for t in range(T + 1):
        np.testing.assert_array_equal(obs[t, base:], expected_history(sequence, t, k, hover))
    # it changes nothing else: the flight and the task's entries are those without it
    np.testing.assert_array_equal(states, plain_states)
    np.testing.assert_array_equal(obs[:, :base], plain)


def test_include_last_action_is_a_history_of_one(fly):
    sequence = given_actions()
    last, _, last_layout, _ = fly(sequence, include_last_action=True)
    one, _, one_layout, _ = fly(sequence, action_history=1)
    both, _, both_layout, _ = fly(sequence, include_last_action=True, action_history=3)
    np.testing.assert_array_equal(last, one)
    assert last_layout == one_layout and "action_history" not in one_layout
    np.testing.assert_array_equal(both[:, : last.shape[1]], last)
    assert both.shape[1] == last.shape[1] + 8


def test_the_history_is_the_actions_as_given_under_latency_and_free_of_noise(fly, hover_action):
    sequence = given_actions()
    k = 6
    late, _, layout, _ = fly(
        sequence,
        action_mode="thrust_rates",
        action_history=k,
        disturbances={"action_delay": 3, "observation_noise_std": 0.05},
    )
    hover = hover_action("thrust_rates")
    history = slice(layout["last_action"].start, layout["action_history"].stop)
    for t in range(T + 1):
        np.testing.assert_array_equal(late[t, history], expected_history(sequence, t, k, hover))


def test_the_space_bounds_the_history():
    env = gym.make("quadenv/Checkpoint-v0", action_history=4)
    layout = env.unwrapped.observation_layout
    space = env.observation_space
    history = slice(layout["last_action"].start, layout["action_history"].stop)
    assert space.shape[0] == history.stop
    assert np.all(space.low[history] == -1.0) and np.all(space.high[history] == 1.0)
    obs, _ = env.reset(seed=0)
    for action in given_actions(steps=10):
        obs, *_ = env.step(action)
        assert space.contains(obs)


@pytest.mark.parametrize("env_id", ["quadenv/Hover-v0", "quadenv/Checkpoint-v0", "quadenv/Track-v0"])
def test_the_vector_env_is_the_single_env_across_autoresets(env_id, hover_action):
    # short episodes, so that every env autoresets: its new episode's history is the hover action
    n, steps, k = 5, 3 * T, 7
    kw = {"action_mode": "thrust_rates", "action_history": k, "max_episode_steps": 20}
    rng = np.random.default_rng(1)
    sequence = rng.uniform(-1.2, 1.2, (steps, n, 4)).astype(np.float32)
    venv = gym.make_vec(env_id, num_envs=n, **kw)
    singles = [gym.make(env_id, **kw) for _ in range(n)]
    vobs, _ = venv.reset(seed=11)
    np.testing.assert_array_equal(
        vobs, np.array([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    )
    history = slice(venv.unwrapped.observation_layout["last_action"].start, vobs.shape[1])
    hover = np.tile(hover_action("thrust_rates"), k)
    pending, starts = [False] * n, 0
    for t in range(steps):
        vobs, *_ = venv.step(sequence[t])
        for i, env in enumerate(singles):
            if pending[i]:  # the next-step autoreset: this step starts the env's new episode
                obs, _ = env.reset()
                pending[i] = False
                starts += 1
                np.testing.assert_array_equal(obs[history], hover)
            else:
                obs, _, terminated, truncated, _ = env.step(sequence[t, i])
                pending[i] = terminated or truncated
            np.testing.assert_array_equal(vobs[i], obs)
    assert starts >= n
    venv.close()


def test_a_pickled_env_keeps_its_history():
    env = gym.make_vec("quadenv/Hover-v0", num_envs=3, action_history=5)
    env.reset(seed=0)
    for action in given_actions(steps=4):
        env.step(np.tile(action, (3, 1)))
    copy = pickle.loads(pickle.dumps(env.unwrapped))
    action = np.tile(given_actions(seed=9, steps=1)[0], (3, 1))
    np.testing.assert_array_equal(env.step(action)[0], copy.step(action)[0])


@pytest.mark.parametrize("bad", [-1, MAX_ACTION_HISTORY + 1, 2.0, True, "4", None])
def test_a_bad_history_is_refused_naming_the_argument(bad):
    with pytest.raises(ValueError, match="action_history"):
        gym.make("quadenv/Hover-v0", action_history=bad)
    with pytest.raises(ValueError, match="action_history"):
        gym.make_vec("quadenv/Hover-v0", num_envs=2, action_history=bad)
