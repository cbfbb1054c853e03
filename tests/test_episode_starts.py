"""Episode starts: what each env's generator draws, and in which order.

Where the generator draws nothing but start states, an env draws the uniforms of its next
``kernel.DRAWS`` starts at once and the kernel consumes them; the starts must be exactly those of
one ``Generator.random(12)`` per start, across refills and reseeding. Where it also draws vehicle
parameters, gusts or observation noise, it draws per start, in the order course, start state,
vehicle parameters, gusts.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding

import quadenv  # noqa: F401
from quadenv.envs import kernel as kn


def one_draw_per_start(seed: int, count: int, task, after_start=None) -> list[np.ndarray]:
    """The start states of ``count`` episodes from a generator seeded like the env's."""
    rng, _ = seeding.np_random(seed)
    starts = []
    for _ in range(count):
        starts.append(task.sample_start(rng, task.goals()))
        if after_start is not None:
            after_start(rng)
    return starts


def starts_of(env, seed: int, count: int) -> list[np.ndarray]:
    env.reset(seed=seed)
    starts = [env.unwrapped.state]
    for _ in range(count - 1):
        env.reset()
        starts.append(env.unwrapped.state)
    return starts


def test_batched_draws_give_the_starts_of_one_draw_per_start():
    env = gym.make("quadenv/Hover-v0")
    assert env.unwrapped._batch._batched_draws
    count = 2 * kn.DRAWS + 3  # across two refills
    expected = one_draw_per_start(7, count, env.unwrapped.task)
    np.testing.assert_array_equal(starts_of(env, 7, count), expected)
    # a new seed discards the draws left from the old generator
    env.reset(seed=7)
    env.reset()
    expected = one_draw_per_start(8, 1, env.unwrapped.task)
    np.testing.assert_array_equal(starts_of(env, 8, 1), expected)


def test_per_start_draws_keep_their_order_under_domain_randomisation():
    env = gym.make("quadenv/Hover-v0", disturbances={"mass_range": 0.2})
    batch = env.unwrapped._batch
    assert not batch._batched_draws
    masses = []

    def draw_parameters(rng):  # the vehicle parameters follow each start state
        masses.append(batch.true_params.m * (1.0 + 0.2 * rng.uniform(-1.0, 1.0, 4)[0]))

    count = kn.DRAWS + 2
    expected = one_draw_per_start(3, count, env.unwrapped.task, draw_parameters)
    env.reset(seed=3)
    seen = [(env.unwrapped.state, env.unwrapped.vehicle_params.m)]
    for _ in range(count - 1):
        env.reset()
        seen.append((env.unwrapped.state, env.unwrapped.vehicle_params.m))
    for (state, mass), start, expected_mass in zip(seen, expected, masses):
        np.testing.assert_array_equal(state, start)
        assert mass == expected_mass


@pytest.mark.parametrize("disturbances", [None, {"gust_std": 0.2, "observation_noise_std": 0.01}])
def test_vector_autoresets_start_the_episodes_a_single_env_would(disturbances):
    # every env ends its episode at every other step: many starts, across refills of the draws
    n = 3
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=n, max_episode_steps=1, disturbances=disturbances)
    singles = [gym.make("quadenv/Hover-v0", disturbances=disturbances) for _ in range(n)]
    vobs, _ = venv.reset(seed=20)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(vobs[i], env.reset(seed=20 + i)[0])
    act = np.zeros((n, 4), dtype=np.float32)
    for step in range(4 * kn.DRAWS):
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(act)
        for i, env in enumerate(singles):
            if step % 2:  # the autoreset step
                obs, info = env.reset()
                assert vrew[i] == 0.0 and not vterm[i] and not vtrunc[i]
            else:
                obs, rew, _, _, info = env.step(act[i])
                assert vrew[i] == rew and vtrunc[i]
            np.testing.assert_array_equal(vobs[i], obs)
            np.testing.assert_array_equal(vinfo["state"][i], info["state"])
            if disturbances is not None:
                np.testing.assert_array_equal(vinfo["wind_force"][i], info["wind_force"])


def test_a_reset_with_options_between_plain_resets():
    # the options reset writes its own start; the plain resets around it keep drawing in order
    env = gym.make("quadenv/Hover-v0")
    task = env.unwrapped.task
    rng, _ = seeding.np_random(4)
    env.reset(seed=4)
    first = task.sample_start(rng, task.goals())
    np.testing.assert_array_equal(env.unwrapped.state, first)
    start = np.zeros(12)
    start[2] = 0.25
    obs, info = env.reset(options={"state": start, "target": (0.0, 0.0, 0.5)})
    np.testing.assert_array_equal(info["state"], start)
    np.testing.assert_allclose(obs[0:3], [0.0, 0.0, 0.25], rtol=0, atol=1e-7)  # target error
    env.reset()
    np.testing.assert_array_equal(env.unwrapped.state, task.sample_start(rng, task.goals()))
    # and the plain reset is back on the configured target
    np.testing.assert_allclose(info["state"][2], 0.25)
    assert env.unwrapped._batch.goals[0, 0].tolist() == list(task.goals()[0])
