"""Action latency, observation delay and the motor-lag range: each is the identity it is
documented as (quadenv.sim.disturbances), drawn per episode where asked, and leaves every other
random number as it was."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv import QuadParams
from quadenv.sim.disturbances import MAX_DELAY, Disturbances

P = QuadParams()
T = 40  # steps per comparison


def actions(seed=0, steps=T, scale=0.3):
    return np.random.default_rng(seed).uniform(-scale, scale, (steps, 4)).astype(np.float32)


def fly(sequence, env_id="quadenv/Hover-v0", seed=3, **kwargs):
    """Observations (T + 1), states (T + 1), rotor speeds (T + 1) and reward terms (T) of one
    episode flown with ``sequence``."""
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    observations, states, rotors, terms = [obs], [info["state"]], [info["rotor_speeds"]], []
    for action in sequence:
        obs, _, terminated, truncated, info = env.step(action)
        observations.append(obs)
        states.append(info["state"])
        rotors.append(info["rotor_speeds"])
        terms.append(info["reward_terms"])
        assert not (terminated or truncated)
    env.close()
    return np.array(observations), np.array(states), np.array(rotors), terms


@pytest.mark.parametrize("mode", ["rotor_speeds", "thrust_torque", "thrust_rates"])
@pytest.mark.parametrize("delay", [1, 3, MAX_DELAY])
def test_action_latency_flies_the_action_given_d_steps_ago(mode, delay, hover_action):
    kw = {"action_mode": mode, "include_last_action": True}
    given = actions()
    shifted = np.vstack([np.tile(hover_action(mode), (delay, 1)), given[:-delay]])
    obs_late, states_late, rotors_late, terms_late = fly(
        given, disturbances={"action_delay": delay}, **kw
    )
    _, states_shifted, rotors_shifted, terms_shifted = fly(shifted, **kw)
    _, _, _, terms_now = fly(given, **kw)
    # the vehicle flies the shifted sequence exactly
    np.testing.assert_array_equal(states_late, states_shifted)
    np.testing.assert_array_equal(rotors_late, rotors_shifted)
    # the reward's state terms are the shifted flight's, its effort term the given action's
    for late, shift, now in zip(terms_late, terms_shifted, terms_now):
        assert late["effort"] == now["effort"]
        assert {k: v for k, v in late.items() if k != "effort"} == {
            k: v for k, v in shift.items() if k != "effort"
        }
    # the last_action entries are the actions as given
    np.testing.assert_array_equal(obs_late[1:, -4:], given)


def test_action_latency_holds_hover_rotor_speeds_for_d_steps():
    # closed form: no motor lag, so the rotors spin at the commanded speed; a full-throttle step
    # command reaches them exactly d steps late
    delay = 2
    full = np.ones((6, 4), dtype=np.float32)
    _, _, rotors, _ = fly(full, action_mode="rotor_speeds", disturbances={"action_delay": delay})
    np.testing.assert_allclose(rotors[1 : delay + 1], P.hover_omega, rtol=1e-6)
    np.testing.assert_allclose(rotors[delay + 1 :], P.omega_max, rtol=1e-12)


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("quadenv/Hover-v0", {}),
        ("quadenv/Checkpoint-v0", {}),
        ("quadenv/Track-v0", {}),
    ],
)
@pytest.mark.parametrize("delay", [1, 4])
def test_observation_delay_observes_the_state_of_d_steps_ago(env_id, kwargs, delay):
    kw = {"action_mode": "thrust_rates", "include_last_action": True, **kwargs}
    given = actions(scale=0.1)
    obs_late, states_late, _, terms_late = fly(
        given, env_id, disturbances={"observation_delay": delay}, **kw
    )
    obs_now, states_now, _, terms_now = fly(given, env_id, **kw)
    # the flight, the reward and the info state are the undelayed ones
    np.testing.assert_array_equal(states_late, states_now)
    assert terms_late == terms_now
    layout = gym.make(env_id, **kw).unwrapped.observation_layout
    # the body entries are those of the state of d steps ago (of the start state before step d)
    for t in range(T + 1):
        past = max(t - delay, 0)
        for name in ("velocity", "rotation", "rates"):
            np.testing.assert_array_equal(obs_late[t, layout[name]], obs_now[past, layout[name]])
        if env_id == "quadenv/Hover-v0":  # every physical entry is a function of the state
            np.testing.assert_array_equal(obs_late[t, :-4], obs_now[past, :-4])
    # what the controller knows of itself is current
    np.testing.assert_array_equal(obs_late[:, layout["last_action"]], obs_now[:, layout["last_action"]])


def test_observation_delay_with_a_target_error_uses_the_present_target():
    # Hover's target_error = target - position(t - d): with a moved target the delayed
    # observation reads the present target against the past position
    delay = 3
    target = np.array([0.5, -0.2, 1.2])
    given = actions(scale=0.1)
    kw = {"action_mode": "thrust_rates", "target": target}
    obs_late, _, _, _ = fly(given, disturbances={"observation_delay": delay}, **kw)
    _, states, _, _ = fly(given, **kw)
    cut = gym.make("quadenv/Hover-v0", **kw).unwrapped.observation_layout["target_error"]
    for t in range(T + 1):
        expected = (target - states[max(t - delay, 0), 0:3]).astype(np.float32)
        np.testing.assert_array_equal(obs_late[t, cut], expected)


def test_delays_hold_over_autoresets_and_the_vector_env_is_the_single_envs():
    d = {
        "action_delay": (1, 3),
        "observation_delay": (0, 2),
        "motor_tau_range": (0.01, 0.05),
        "mass_range": 0.2,
        "gust_std": 0.3,
        "observation_noise_std": 0.01,
    }
    n, env_id = 4, "quadenv/Hover-v0"
    kw = {"disturbances": d, "max_episode_steps": 9, "action_mode": "thrust_rates"}
    venv = gym.make_vec(env_id, num_envs=n, **kw)
    singles = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, **kw)] * n, autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP
    )
    np.testing.assert_array_equal(venv.reset(seed=5)[0], singles.reset(seed=5)[0])
    seen = set()
    for action in np.random.default_rng(1).uniform(-0.3, 0.3, (60, n, 4)).astype(np.float32):
        out_v, out_s = venv.step(action), singles.step(action)
        np.testing.assert_array_equal(out_v[0], out_s[0])
        np.testing.assert_array_equal(out_v[1], out_s[1])
        for i in range(n):
            delays = venv.unwrapped.env_delays(i)
            assert delays == singles.envs[i].unwrapped.delays
            seen.add(delays)
    assert {a for a, _ in seen} == {1, 2, 3} and {o for _, o in seen} == {0, 1, 2}


def test_delay_ranges_draw_every_value_about_equally():
    env = gym.make(
        "quadenv/Hover-v0", disturbances={"action_delay": (1, 2), "observation_delay": (0, 4)}
    )
    draws = []
    for seed in range(500):
        env.reset(seed=seed)
        draws.append(env.unwrapped.delays)
    draws = np.array(draws)
    counts_a = np.bincount(draws[:, 0], minlength=3)[1:]
    counts_o = np.bincount(draws[:, 1], minlength=5)
    # binomial spreads: 250 +- 11 and 100 +- 9 (4 sigma bounds)
    assert np.all(np.abs(counts_a - 250) < 45) and np.all(np.abs(counts_o - 100) < 36)
    fixed = gym.make("quadenv/Hover-v0", disturbances={"action_delay": 2})
    fixed.reset(seed=0)
    assert fixed.unwrapped.delays == (2, 0)


def test_motor_tau_range_draws_each_episodes_lag_and_the_rotors_follow_it():
    lo, hi, dt = 0.02, 0.08, 0.01
    env = gym.make(
        "quadenv/Hover-v0", action_mode="rotor_speeds", disturbances={"motor_tau_range": (lo, hi)}
    )
    taus = []
    for seed in range(100):
        env.reset(seed=seed)
        taus.append(env.unwrapped.vehicle_params.motor_tau)
    assert lo <= min(taus) < lo + 0.1 * (hi - lo) and hi - 0.1 * (hi - lo) < max(taus) <= hi
    # the flight controller keeps the nominal vehicle
    assert env.unwrapped.params.motor_tau == P.motor_tau
    # closed form of the first-order lag with this episode's time constant
    state = np.zeros(12)
    state[0:3] = env.unwrapped.task.target
    env.reset(seed=7, options={"state": state})
    tau = env.unwrapped.vehicle_params.motor_tau
    speeds = [env.step(np.ones(4, dtype=np.float32))[4]["rotor_speeds"][0] for _ in range(8)]
    t = dt * np.arange(1, 9)
    expected = P.omega_max + (P.hover_omega - P.omega_max) * np.exp(-t / tau)
    np.testing.assert_allclose(speeds, expected, rtol=1e-12)


@pytest.mark.parametrize(
    "extra",
    [
        {"action_delay": 2},
        {"observation_delay": (1, 3)},
        {"action_delay": (0, 5), "observation_delay": 4},
    ],
)
def test_switching_delays_on_leaves_every_other_draw_as_it_was(extra):
    # the delays are drawn after the vehicle and the first gust: the vehicles, the gusts and the
    # start states are those of the env without them
    base = {"mass_range": 0.2, "k_range": 0.05, "gust_std": 0.5}
    plain = gym.make_vec("quadenv/Hover-v0", num_envs=3, disturbances=base)
    late = gym.make_vec("quadenv/Hover-v0", num_envs=3, disturbances={**base, **extra})
    _, info_plain = plain.reset(seed=11)
    _, info_late = late.reset(seed=11)
    np.testing.assert_array_equal(info_plain["state"], info_late["state"])
    for i in range(3):
        assert plain.unwrapped.env_vehicle_params(i) == late.unwrapped.env_vehicle_params(i)
    np.testing.assert_array_equal(info_plain["wind_force"], info_late["wind_force"])


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"action_delay": MAX_DELAY + 1}, "action_delay"),
        ({"action_delay": -1}, "action_delay"),
        ({"action_delay": 1.5}, "action_delay"),
        ({"action_delay": True}, "action_delay"),
        ({"action_delay": (3, 1)}, "action_delay"),
        ({"observation_delay": (0, 1, 2)}, "observation_delay"),
        ({"observation_delay": "2"}, "observation_delay"),
        ({"motor_tau_range": (0.05, 0.01)}, "motor_tau_range"),
        ({"motor_tau_range": (-0.01, 0.01)}, "motor_tau_range"),
        ({"motor_tau_range": (0.01,)}, "motor_tau_range"),
        ({"motor_tau_range": (0.01, 0.02), "motor_tau": 0.03}, "motor_tau"),
    ],
)
def test_bad_delays_and_lag_ranges_raise(values, match):
    with pytest.raises(ValueError, match=match):
        Disturbances.from_dict(values)


def test_delays_from_a_mapping_with_lists():
    d = Disturbances.from_dict({"action_delay": [1, 2], "motor_tau_range": [0.01, 0.02]})
    assert d.action_delay == (1, 2) and d.observation_delay == (0, 0)
    assert d.motor_tau_range == (0.01, 0.02) and d.vehicles_differ
