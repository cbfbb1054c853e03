"""The action mappings of the kernel are the inverses of quadenv.sim.actions' encoders, mode by mode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv
from quadenv import QuadParams
from quadenv.sim.actions import (
    RateLoop,
    encode_rotor_speeds,
    encode_thrust_rates,
    encode_thrust_torque,
    encode_wrench,
    rates_for_torque,
)

P = QuadParams()
RNG = np.random.default_rng(3)


def env_at(mode, state):
    env = gym.make("quadenv/Hover-v0", action_mode=mode).unwrapped
    env.reset(seed=0, options={"state": state})
    return env


def feasible_wrenches(n=20):
    """Wrenches that the rotors can realise (from speeds well inside the limits)."""
    return quadenv.rotor_wrench(RNG.uniform(450.0, 800.0, (n, 4)), P)


def test_rotor_speeds_mode_commands_the_encoded_speeds():
    for omega in RNG.uniform(0.0, 880.0, (20, 4)):
        env = env_at("rotor_speeds", np.zeros(12))
        _, _, _, _, info = env.step(encode_rotor_speeds(omega, P))
        # float32 actions: speeds to within 880 rad/s * 2^-24
        np.testing.assert_allclose(info["rotor_speeds"], omega, atol=1e-4)


def test_thrust_torque_mode_applies_the_encoded_wrench():
    for wrench in feasible_wrenches():
        env = env_at("thrust_torque", np.zeros(12))
        _, _, _, _, info = env.step(encode_thrust_torque(wrench, P))
        applied = quadenv.rotor_wrench(info["rotor_speeds"], P)
        np.testing.assert_allclose(applied, wrench, rtol=1e-5, atol=1e-6)


def test_thrust_rates_mode_applies_the_torque_its_set_point_was_made_for():
    loop = RateLoop()
    for wrench in feasible_wrenches():
        state = np.zeros(12)
        state[9:12] = RNG.uniform(-0.3, 0.3, 3)  # the gyroscopic coupling of the loop matters
        env = env_at("thrust_rates", state)
        rates = rates_for_torque(wrench[1:], state[9:12], loop, P)
        if np.any(np.abs(rates) > loop.rate_max):
            continue  # beyond the set-point range the action clips
        _, _, _, _, info = env.step(encode_thrust_rates(wrench[0], rates, loop, P))
        applied = quadenv.rotor_wrench(info["rotor_speeds"], P)
        np.testing.assert_allclose(applied, wrench, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("mode", ["rotor_speeds", "thrust_torque", "thrust_rates"])
def test_encode_wrench_hover_holds_hover_in_every_mode(mode):
    env = env_at(mode, np.zeros(12))
    action = encode_wrench([P.hover_thrust, 0.0, 0.0, 0.0], mode, P, RateLoop(), nu=np.zeros(3))
    _, _, _, _, info = env.step(action)
    np.testing.assert_allclose(info["rotor_speeds"], P.hover_omega, rtol=1e-6)
    assert np.abs(info["state"][6:12]).max() < 1e-5


def test_encoders_reject_bad_input():
    with pytest.raises(ValueError, match="action_mode"):
        encode_wrench([1, 0, 0, 0], "rotors", P, RateLoop())
    with pytest.raises(ValueError, match="nu"):
        encode_wrench([1, 0, 0, 0], "thrust_rates", P, RateLoop())
    with pytest.raises(ValueError, match="gain"):
        RateLoop(gain=(1.0, -1.0, 1.0))
