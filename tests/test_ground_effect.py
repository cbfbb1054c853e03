"""The ground effect near the floor (``disturbances={"ground_effect_radius": R}``): each rotor's
thrust times Cheeseman and Bennett's ``1 / (1 - (R / 4 h)^2)`` at its own height h above the
floor, held at its value for h = R / 2 below that; checked against the closed form at hover, tilted
and far away, off where R is 0, RK4's fourth order with it on, and the single and vector envs
alike."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv import QuadParams
from quadenv.sim.dynamics import hover_state, state_derivative, step

P = QuadParams()
RADIUS = 0.12  # [m] a 9.5-inch propeller


def cheeseman_bennett(h, radius=RADIUS):
    """T_IGE / T_OGE at rotor height h, held below h = R / 2."""
    h = np.maximum(h, radius / 2)
    return 1.0 / (1.0 - (radius / (4.0 * h)) ** 2)


@pytest.mark.parametrize("height", [0.03, 0.06, 0.1, 0.2, 0.5])
def test_at_hover_speed_the_floor_pushes_up_by_the_thrust_ratio(height):
    floor = -0.7
    s = hover_state((0.3, -0.2, floor + height), yaw=0.8)
    w = np.full(4, P.hover_omega)
    d = state_derivative(s, w, P, ground_effect=(floor, RADIUS))
    # level: every rotor at the same height; k w^2 4 = m g, so the net is m g (f - 1) up
    np.testing.assert_allclose(d[8], P.g * (cheeseman_bennett(height) - 1.0), rtol=1e-12)
    np.testing.assert_allclose(d[6:8], 0.0, atol=1e-12)
    np.testing.assert_allclose(d[9:12], 0.0, atol=1e-12)


def test_a_tilted_vehicle_near_the_floor_feels_each_rotor_at_its_own_height():
    floor, z = 0.0, 0.15
    phi, theta = 0.2, -0.15
    s = hover_state((0.0, 0.0, z))
    s[3], s[4] = phi, theta
    w = np.array([600.0, 640.0, 610.0, 630.0])
    d = state_derivative(s, w, P, ground_effect=(floor, RADIUS), drag=False, gyroscopic=False)
    plain = state_derivative(s, w, P, drag=False, gyroscopic=False)
    # the rotors' heights: z plus the z part of their arm, l times body +x (rotor 1), -x (3),
    # +y (4) and -y (2): where Eq. 8's torques put them (a thrust at +y rolls positive, one at
    # +x pitches negative); R_IB's third row is (-sin theta, cos theta sin phi, cos theta cos phi)
    ex_z, ey_z = -np.sin(theta), np.cos(theta) * np.sin(phi)
    heights = z + P.l * np.array([ex_z, -ey_z, -ex_z, ey_z])
    f = cheeseman_bennett(heights)
    u = P.k * w**2 * f
    thrust = u.sum()
    tau_phi, tau_theta = P.l * (u[3] - u[1]), P.l * (u[2] - u[0])
    np.testing.assert_allclose(d[8] + P.g, thrust * np.cos(theta) * np.cos(phi) / P.m, rtol=1e-12)
    np.testing.assert_allclose(d[9], tau_phi / P.Ixx, rtol=1e-12)
    np.testing.assert_allclose(d[10], tau_theta / P.Iyy, rtol=1e-12)
    np.testing.assert_allclose(d[11], plain[11], rtol=1e-12)  # the rotors' drag torque: unchanged
    # the lower rotors lift more: the floor rights the vehicle (phi > 0, theta < 0)
    assert d[9] < plain[9] and d[10] > plain[10]


def test_far_from_the_floor_and_off_it_is_the_plain_model():
    w = np.array([600.0, 640.0, 610.0, 630.0])
    s = hover_state((0.0, 0.0, 50.0))
    s[3:6] = (0.1, -0.2, 0.3)
    plain = state_derivative(s, w, P)
    far = state_derivative(s, w, P, ground_effect=(0.0, RADIUS))
    # (R / 4h)^2 < 4e-7 of each thrust: within 1e-5 of the thrust's ~10 m/s^2 and its torques
    np.testing.assert_allclose(far, plain, rtol=0, atol=1e-5)
    assert np.abs(far - plain).max() > 0
    np.testing.assert_array_equal(state_derivative(s, w, P, ground_effect=(0.0, 0.0)), plain)
    low = hover_state((0.0, 0.0, 0.01))
    np.testing.assert_array_equal(
        state_derivative(low, w, P, ground_effect=(0.0, 0.0)), state_derivative(low, w, P)
    )


def test_below_half_a_radius_the_ratio_holds_its_value_at_half_a_radius():
    w = np.full(4, P.hover_omega)
    at_half = state_derivative(hover_state((0, 0, RADIUS / 2)), w, P, ground_effect=(0.0, RADIUS))
    for h in (RADIUS / 3, RADIUS / 8, 0.0, -0.05):
        d = state_derivative(hover_state((0, 0, h)), w, P, ground_effect=(0.0, RADIUS))
        np.testing.assert_allclose(d[8], at_half[8], rtol=1e-12)
    np.testing.assert_allclose(at_half[8], P.g / 3.0, rtol=1e-12)  # f(R/2) = 4/3


def test_rk4_keeps_its_fourth_order_near_the_floor():
    s0 = hover_state((0.0, 0.0, 0.25))
    s0[3], s0[8] = 0.1, -0.6  # rolled, descending towards the floor
    w = np.array([630.0, 610.0, 640.0, 600.0])
    ground = (0.0, RADIUS)
    t = 0.2
    reference = step(s0, w, t, P, substeps=4096, ground_effect=ground)
    errors = [
        np.abs(step(s0, w, t, P, substeps=n, ground_effect=ground) - reference).max()
        for n in (8, 16, 32)
    ]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(rates > 3.7), (errors, rates)
    # and the effect is felt: the flight differs from the plain model's
    assert np.abs(reference - step(s0, w, t, P, substeps=4096)).max() > 1e-3


def land_kwargs(radius):
    return {"disturbances": {"ground_effect_radius": radius}, "action_mode": "rotor_speeds"}


def test_the_env_flies_the_floor_of_its_flight_volume():
    # the hover task's flight volume: the target plus or minus its half extent; start just above
    # its floor at rest, rotors at hover speed: the floor pushes the vehicle up
    env = gym.make("quadenv/Hover-v0", **land_kwargs(RADIUS))
    lo, _ = env.unwrapped.task.bounds(env.unwrapped.task.goals())
    start = hover_state((lo[0] + 1.0, lo[1] + 1.0, lo[2] + 0.1))
    _, info = env.reset(seed=0, options={"state": start})
    from quadenv.sim.actions import encode_rotor_speeds

    hover = encode_rotor_speeds(np.full(4, P.hover_omega), P)
    _, _, _, _, info = env.step(hover)
    flown = info["rotor_speeds"]  # the float32 action's decoding of the hover speed
    expected = step(start, flown, 0.01, P, ground_effect=(lo[2], RADIUS))
    np.testing.assert_allclose(info["state"], expected, rtol=1e-12, atol=1e-12)
    assert info["state"][8] > 0.0  # lifted
    env.close()


def test_the_vector_env_flies_the_single_env_s_ground_effect():
    kw = {"disturbances": {"ground_effect_radius": RADIUS, "mass_range": 0.1}, "max_episode_steps": 60}
    n, env_id = 3, "quadenv/Hover-v0"
    venv = gym.make_vec(env_id, num_envs=n, **kw)
    singles = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, **kw)] * n, autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP
    )
    np.testing.assert_array_equal(venv.reset(seed=1)[0], singles.reset(seed=1)[0])
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (150, n, 4)).astype(np.float32)
    actions[:, :, 0] = -0.6  # sinking towards the floor
    for action in actions:
        out_v, out_s = venv.step(action), singles.step(action)
        for got, expected in zip(out_v[:4], out_s[:4]):
            np.testing.assert_array_equal(got, expected)
    venv.close()


def test_bad_radii_are_refused():
    with pytest.raises(ValueError, match="ground_effect_radius"):
        gym.make("quadenv/Hover-v0", disturbances={"ground_effect_radius": -0.1})
    with pytest.raises(ValueError, match="ground_effect"):
        state_derivative(hover_state(), np.full(4, P.hover_omega), P, ground_effect=(0.0, -1.0))
