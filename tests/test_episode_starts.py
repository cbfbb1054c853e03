"""Episode starts: what each env's generator draws, and in which order.

Each start of the fixed course takes the 12 uniforms of one ``Generator.random(12)``, drawn by the
step from the generator's state (quadenv.sim.pcg64) in the single env and the vector env alike:
the starts must be exactly those of numpy's draws, numpy's Generator, brought up to date, exactly
where the draws left it, and the order course, start state, vehicle parameters, gusts.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

import quadenv  # noqa: F401


def start_of(rng, task) -> np.ndarray:
    """numpy's start of a Hover task: its centre plus the half-widths times 2 u - 1."""
    return task.start_center() + task.start.half_widths * (2.0 * rng.random(12) - 1.0)


def one_draw_per_start(seed: int, count: int, task, after_start=None) -> list[np.ndarray]:
    """The start states of ``count`` episodes from a generator seeded like the env's."""
    rng, _ = seeding.np_random(seed)
    starts = []
    for _ in range(count):
        starts.append(start_of(rng, task))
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


def test_single_env_starts_are_one_draw_per_start():
    env = gym.make("quadenv/Hover-v0")
    count = 40
    expected = one_draw_per_start(7, count, env.unwrapped.task)
    np.testing.assert_array_equal(starts_of(env, 7, count), expected)
    # the generator has drawn those starts and nothing more
    rng, _ = seeding.np_random(7)
    rng.random(12 * count)
    assert env.unwrapped.np_random.bit_generator.state == rng.bit_generator.state
    expected = one_draw_per_start(8, 1, env.unwrapped.task)
    np.testing.assert_array_equal(starts_of(env, 8, 1), expected)


def test_per_start_draws_keep_their_order_under_domain_randomisation():
    env = gym.make("quadenv/Hover-v0", disturbances={"mass_range": 0.2})
    batch = env.unwrapped._batch
    masses = []

    def draw_parameters(rng):  # the vehicle parameters follow each start state
        masses.append(batch.true_params.m * (1.0 + 0.2 * rng.uniform(-1.0, 1.0, 4)[0]))

    count = 34
    expected = one_draw_per_start(3, count, env.unwrapped.task, draw_parameters)
    env.reset(seed=3)
    seen = [(env.unwrapped.state, env.unwrapped.vehicle_params.m)]
    for _ in range(count - 1):
        env.reset()
        seen.append((env.unwrapped.state, env.unwrapped.vehicle_params.m))
    for (state, mass), start, expected_mass in zip(seen, expected, masses):
        np.testing.assert_array_equal(state, start)
        assert mass == expected_mass


RANDOMISED = {"mass_range": 0.3, "inertia_range": 0.2, "k_range": 0.1, "b_range": 0.1,
              "motor_tau": 0.02, "wind_velocity": (1.0, 0.0, 0.0)}  # fmt: skip


@pytest.mark.parametrize(
    "disturbances", [None, RANDOMISED, {"gust_std": 0.2, "observation_noise_std": 0.01}]
)
def test_vector_autoresets_start_the_episodes_a_single_env_would(disturbances):
    # every env ends its episode at every other step: many starts (gusts and noise included),
    # the single env's numbers
    n = 3
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=n, max_episode_steps=1, disturbances=disturbances)
    singles = [gym.make("quadenv/Hover-v0", disturbances=disturbances) for _ in range(n)]
    vobs, _ = venv.reset(seed=20)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(vobs[i], env.reset(seed=20 + i)[0])
    act = np.zeros((n, 4), dtype=np.float32)
    for step in range(80):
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
            assert venv.unwrapped._batch.vehicle_params(i) == env.unwrapped.vehicle_params
            if disturbances is not None:
                np.testing.assert_array_equal(vinfo["wind_force"][i], info["wind_force"])


def test_a_reset_with_options_between_plain_resets():
    # the options reset writes its own start; the plain resets around it keep drawing in order
    env = gym.make("quadenv/Hover-v0")
    task = env.unwrapped.task
    rng, _ = seeding.np_random(4)
    env.reset(seed=4)
    first = start_of(rng, task)
    np.testing.assert_array_equal(env.unwrapped.state, first)
    start = np.zeros(12)
    start[2] = 0.25
    obs, info = env.reset(options={"state": start, "target": (0.0, 0.0, 0.5)})
    np.testing.assert_array_equal(info["state"], start)
    np.testing.assert_allclose(obs[0:3], [0.0, 0.0, 0.25], rtol=0, atol=1e-7)  # target error
    env.reset()
    np.testing.assert_array_equal(env.unwrapped.state, start_of(rng, task))
    # and the plain reset is back on the configured target
    np.testing.assert_allclose(info["state"][2], 0.25)
    assert env.unwrapped._batch.goals[0, 0].tolist() == list(task.goals()[0])


def kernel_drawn_vector_env(n: int, seed: int, steps: int, **kwargs):
    """A vector env whose episodes end at every other step, after ``steps`` steps: 1 + steps // 2
    starts per env, drawn by the step."""
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=n, max_episode_steps=1, **kwargs)
    venv.reset(seed=seed)
    act = np.zeros((n, 4), dtype=np.float32)
    for _ in range(steps):
        venv.step(act)
    return venv


def test_kernel_draws_leave_each_generator_where_python_draws_would():
    n, steps = 4, 41
    venv = kernel_drawn_vector_env(n, 30, steps)
    batch = venv.unwrapped._batch
    for i in range(n):
        rng, _ = seeding.np_random(30 + i)
        rng.random(12 * (1 + steps // 2))
        assert batch.generator(i).bit_generator.state == rng.bit_generator.state
        assert venv.unwrapped.env_np_random(i).bit_generator.state == rng.bit_generator.state


@pytest.mark.parametrize("autoreset_mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_a_vector_reset_with_options_between_kernel_drawn_starts(autoreset_mode):
    # the options reset draws from the generators in Python; the plain starts after it go on
    # from where they are, drawn by the step again
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2, max_episode_steps=1,
                        autoreset_mode=autoreset_mode)  # fmt: skip
    task = venv.unwrapped.task
    rngs = [seeding.np_random(9 + i)[0] for i in range(2)]
    venv.reset(seed=9)
    act = np.zeros((2, 4), dtype=np.float32)
    for _ in range(5):
        venv.step(act)
    starts = 1 + (5 if autoreset_mode == AutoresetMode.SAME_STEP else 5 // 2)
    for rng in rngs:
        rng.random(12 * starts)
    start = np.zeros(12)
    start[2] = 0.2
    venv.reset(options={"state": start})
    np.testing.assert_array_equal(venv.unwrapped.state, [start, start])
    venv.step(act)  # truncated
    obs, *_ = venv.step(act)  # NEXT_STEP: the autoreset; SAME_STEP: one more start
    if autoreset_mode == AutoresetMode.SAME_STEP:
        for rng in rngs:
            rng.random(12)
    expected = [start_of(rng, task) for rng in rngs]
    np.testing.assert_array_equal(venv.unwrapped.state, expected)


def test_a_pickled_vector_env_goes_on_drawing_the_same_starts():
    import pickle

    venv = kernel_drawn_vector_env(3, 12, 7)
    clone = pickle.loads(pickle.dumps(venv.unwrapped))
    act = np.zeros((3, 4), dtype=np.float32)
    for _ in range(9):
        a, b = venv.step(act), clone.step(act)
        np.testing.assert_array_equal(a[0], b[0])
    for i in range(3):
        theirs = clone._batch.generator(i).bit_generator.state
        assert venv.unwrapped._batch.generator(i).bit_generator.state == theirs


def test_a_generator_python_drew_from_goes_on_in_the_step():
    # the Generator follows the step's row (QuadBatch.generator, the single env's np_random),
    # Python draws from it, and the next step's noise goes on from where Python left it
    d = {"observation_noise_std": 0.01, "gust_std": 0.2}
    venv = gym.make_vec("quadenv/Hover-v0", num_envs=2, disturbances=d)
    single = gym.make("quadenv/Hover-v0", disturbances=d)
    venv.reset(seed=5)
    single.reset(seed=6)
    act = np.zeros((2, 4), dtype=np.float32)
    for _ in range(3):
        venv.step(act)
        single.step(act[1])
    batch = venv.unwrapped._batch
    batch.generator(1).random(3)
    single.unwrapped.np_random.random(3)
    for _ in range(3):
        np.testing.assert_array_equal(venv.step(act)[0][1], single.step(act[1])[0])
    assert not batch._lent  # the rows follow the Generators again


def test_np_random_is_up_to_date_and_drawn_from_by_the_next_step():
    """The single env's np_random after steps is where numpy's own draws would leave it (a
    reset's 12 uniforms, then each step's gust and observation noise), and what Python draws
    from it the next steps do not draw again."""
    d = {"observation_noise_std": 0.01}
    env = gym.make("quadenv/Hover-v0", disturbances=d)
    twin = gym.make("quadenv/Hover-v0", disturbances=d)
    env.reset(seed=2)
    twin.reset(seed=2)
    act = np.zeros(4, dtype=np.float32)
    for _ in range(4):
        env.step(act)
        twin.step(act)
    rng, _ = seeding.np_random(2)
    rng.random(12)
    for _ in range(5):  # the first observation's noise, then four steps' (float32 normals)
        rng.standard_normal(env.observation_space.shape[0], dtype=np.float32)
    assert env.unwrapped.np_random.bit_generator.state == rng.bit_generator.state
    drawn = env.unwrapped.np_random.random(5)
    np.testing.assert_array_equal(drawn, twin.unwrapped.np_random.random(5))
    np.testing.assert_array_equal(env.step(act)[0], twin.step(act)[0])


def test_an_env_pickled_with_other_row_layouts_is_refused():
    # rows laid out by another quadenv version (here: generator rows with 16 values) would be
    # read past their ends; unpickling says so instead
    import pickle

    venv = kernel_drawn_vector_env(2, 3, 2)
    batch = venv.unwrapped._batch
    batch.draws = np.zeros((2, 16), dtype=np.uint64)
    with pytest.raises(ValueError, match="another version of quadenv: its draws rows hold 16"):
        pickle.loads(pickle.dumps(venv.unwrapped))
