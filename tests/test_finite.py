"""No non-finite value ever escapes: over parameters, disturbances, reset states and actions, every
accepted configuration gives finite observations inside the observation space and finite rewards
(an integration that blows up ends its episode as ``non_finite``), and every refused one raises
``ValueError`` at make or reset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import quadenv  # noqa: F401
from quadenv import QuadParams
from quadenv.sim.actions import ACTION_MODES

TABLE1 = QuadParams()


def scaled(value: float, decades: float = 4.0):
    """Table 1's value times a factor of up to 10**decades either way."""
    return st.floats(-decades, decades).map(lambda e: value * 10.0**e)


@st.composite
def params(draw):
    inertia = draw(scaled(TABLE1.Ixx, 6))
    omega_min = draw(st.sampled_from([0.0, 100.0]))
    return {
        "m": draw(scaled(TABLE1.m)),
        "l": draw(scaled(TABLE1.l, 2)),
        "k": draw(scaled(TABLE1.k)),
        "b": draw(scaled(TABLE1.b)),
        "I_M": draw(scaled(TABLE1.I_M)),
        "Ixx": inertia,
        "Iyy": inertia,
        "Izz": inertia * draw(st.floats(0.1, 2.0)),
        "Ax": draw(st.floats(0.0, 10.0)),
        "Ay": draw(st.floats(0.0, 10.0)),
        "Az": draw(st.floats(0.0, 10.0)),
        "omega_min": omega_min,
        "omega_max": omega_min + draw(scaled(800.0, 3)),
        "motor_tau": draw(st.sampled_from([0.0, 1e-4, 0.02, 1.0])),
    }


@st.composite
def disturbances(draw):
    wind = st.floats(-100.0, 100.0)
    return {
        "wind_velocity": (draw(wind), draw(wind), draw(wind)),
        "gust_std": draw(st.floats(0.0, 100.0)),
        "gust_timescale": draw(st.floats(1e-4, 100.0)),
        "observation_noise_std": draw(st.floats(0.0, 100.0)),
        "motor_tau": draw(st.sampled_from([None, 0.0, 1e-4, 0.05])),
        "mass_range": draw(st.floats(0.0, 0.9)),
        "inertia_range": draw(st.floats(0.0, 0.9)),
        "k_range": draw(st.floats(0.0, 0.9)),
        "b_range": draw(st.floats(0.0, 0.9)),
    }


@st.composite
def start_states(draw, target):
    """Start states near the limits the envs accept (some past them, which must raise)."""
    s = np.zeros(12)
    s[0:3] = np.asarray(target) + [draw(st.floats(-4.5, 4.5)) for _ in range(3)]
    s[3:6] = [draw(st.floats(-3.2, 3.2)) for _ in range(3)]
    s[4] = draw(st.floats(-1.5, 1.5))
    s[6:9] = [draw(st.floats(-110.0, 110.0)) for _ in range(3)]
    s[9:12] = [draw(st.floats(-110.0, 110.0)) for _ in range(3)]
    return s


ACTIONS = st.lists(
    st.one_of(
        st.lists(st.floats(-10.0, 10.0), min_size=4, max_size=4),
        st.lists(st.sampled_from([-1.0, 1.0]), min_size=4, max_size=4),  # bang-bang
    ),
    min_size=1,
    max_size=8,
)


def make_or_refuse(env_id, **kwargs):
    """The env, or None where the configuration is refused (with a ValueError, never another)."""
    try:
        return gym.make(env_id, **kwargs)
    except ValueError:
        return None


def assert_finite(env, obs, reward=0.0):
    assert np.all(np.isfinite(obs)), obs
    assert env.observation_space.contains(obs)
    assert np.isfinite(reward)


def fly(env, start, actions, steps=120):
    """Reset (from ``start`` where given) and fly the actions in turn; every value finite."""
    options = None if start is None else {"state": start}
    try:
        obs, _ = env.reset(seed=0, options=options)
    except ValueError:
        assert start is not None  # only given states are refused
        return
    assert_finite(env, obs)
    for t in range(steps):
        action = np.asarray(actions[t % len(actions)], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        assert_finite(env, obs, reward)
        assert all(np.isfinite(v) for v in info["reward_terms"].values())
        if terminated or truncated:
            obs, _ = env.reset()
            assert_finite(env, obs)


SETTINGS = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


@SETTINGS
@given(
    p=params(),
    d=disturbances(),
    mode=st.sampled_from(ACTION_MODES),
    substeps=st.sampled_from([1, 4]),
    data=st.data(),
    actions=ACTIONS,
)
def test_hover_is_finite_over_params_disturbances_starts_and_actions(p, d, mode, substeps, data,
                                                                     actions):  # fmt: skip
    env = make_or_refuse("quadenv/Hover-v0", params=p, disturbances=d, action_mode=mode,
                         substeps=substeps, include_last_action=True)  # fmt: skip
    assume(env is not None)
    start = data.draw(st.one_of(st.none(), start_states((0.0, 0.0, 1.0))))
    fly(env, start, actions)


@SETTINGS
@given(p=params(), d=disturbances(), mode=st.sampled_from(ACTION_MODES), actions=ACTIONS,
       layout=st.sampled_from(["L", "random"]))  # fmt: skip
def test_checkpoint_is_finite_over_params_disturbances_and_actions(p, d, mode, actions, layout):
    env = make_or_refuse("quadenv/Checkpoint-v0", params=p, disturbances=d, action_mode=mode,
                         layout=layout)  # fmt: skip
    assume(env is not None)
    fly(env, None, actions)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(p=params(), d=disturbances(), mode=st.sampled_from(ACTION_MODES), seed=st.integers(0, 99))
def test_vector_env_is_finite_over_params_and_disturbances(p, d, mode, seed):
    try:
        venv = gym.make_vec("quadenv/Hover-v0", num_envs=8, params=p, disturbances=d,
                            action_mode=mode, max_episode_steps=50)  # fmt: skip
    except ValueError:
        assume(False)
    obs, _ = venv.reset(seed=seed)
    assert np.all(np.isfinite(obs))
    rng = np.random.default_rng(seed)
    for _ in range(120):
        actions = np.sign(rng.uniform(-1, 1, (8, 4))).astype(np.float32)
        obs, reward, _, _, _ = venv.step(actions)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        assert venv.observation_space.contains(obs)


@pytest.mark.parametrize(
    "p",
    [
        # each diverges within its first step, past the kernel's STATE_LIMIT (a sum of magnitudes
        # of 1e7), which it checks before the flight volume and the tilt. Rotors 1 and 3 at
        # omega_max = 880 rad/s and 2 and 4 stopped:
        {"Ixx": 1e-9, "Iyy": 1e-9, "Izz": 1.5e-9},  # r to 1e6 rad/s, p and q coupled to 4e20
        {"m": 1e-7},  # drag too stiff for the step (A / m = 2.5e6 /s): 3e17 m/s
        {"m": 1e-300},  # overflows: inf and NaN
        {"k": 1e3},  # a thrust of 1.5e9 N: 3e7 m/s
    ],
)
def test_diverging_flights_end_non_finite(p):
    env = gym.make("quadenv/Hover-v0", action_mode="rotor_speeds", params=p)
    obs, _ = env.reset(seed=0)
    reasons = []
    for _ in range(50):
        start = env.unwrapped.state.copy()
        obs, reward, terminated, _, info = env.step(np.array([1, -1, 1, -1], np.float32))
        assert_finite(env, obs, reward)
        assert terminated  # on the first step of every episode
        reasons.append(info["termination_reason"])
        np.testing.assert_array_equal(info["state"], start)  # the last finite state
        env.reset()
    assert reasons == ["non_finite"] * 50
