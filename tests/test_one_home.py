"""Each equation has one implementation, and each place that uses it gives the equation's closed
form: the rotation R_IB (Eq. 3) of the helpers and of the env kernel's observation, the actuator
limits of the helpers, QuadParams' properties and the action encoders (from Table 1 and Eqs. 7-8),
and the ``thrust_torque`` decoding of the helpers, of the kernel's own copy and of an env's rotor
speeds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401  (registers the envs)
from quadenv.sim import blocks, kernel
from quadenv.sim import conventions as cv
from quadenv.sim import rows as sim_rows
from quadenv.sim.actions import thrust_range as action_thrust_range
from quadenv.sim.actions import torque_max
from quadenv.sim.dynamics import hover_state, rotation_from_sincos, rotation_matrix, sincos_angles
from quadenv.sim.params import MODEL_SIZE, QuadParams
from quadenv.sim.rotors import (
    ground_factors,
    load_params,
    mixer_inverse,
    model_row,
    model_strided,
    model_tuple,
    thrust_from_unit,
    thrust_range,
    torque_spans,
    torques_from_unit,
    wrench_from_squares,
)

PARAMS = [
    QuadParams(),
    QuadParams(omega_min=123.456789, omega_max=987.654321, k=3.1234567e-6, b=1.2345e-7, l=0.2345678),
]


def eq3(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_IB = R_z(psi) R_y(theta) R_x(phi) (Eq. 3), by numpy's matrix product."""
    c, s = np.cos, np.sin
    rz = np.array([[c(psi), -s(psi), 0.0], [s(psi), c(psi), 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[c(theta), 0.0, s(theta)], [0.0, 1.0, 0.0], [-s(theta), 0.0, c(theta)]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c(phi), -s(phi)], [0.0, s(phi), c(phi)]])
    return rz @ ry @ rx


def closed_forms(params: QuadParams) -> tuple[tuple[float, float], tuple[float, float, float]]:
    """(T_min, T_max) and the largest (|tau_phi|, |tau_theta|, |tau_psi|) of Eqs. 7-8 (with E2):
    all four rotors at omega_min or omega_max; one rotor at omega_max and the opposite one at
    omega_min (roll, pitch: l k (w^2 - w^2)), one spin pair against the other (yaw: 2 b (...))."""
    w2_min, w2_max = params.omega_min**2, params.omega_max**2
    thrusts = (4.0 * params.k * w2_min, 4.0 * params.k * w2_max)
    roll = params.l * params.k * (w2_max - w2_min)
    return thrusts, (roll, roll, 2.0 * params.b * (w2_max - w2_min))


def test_rotation_helpers_are_eq3():
    rng = np.random.default_rng(0)
    for _ in range(200):
        s = np.zeros(12)
        s[cv.ETA] = rng.uniform(-3.0, 3.0, 3)
        R = rotation_from_sincos(sincos_angles(tuple(s)))
        np.testing.assert_allclose(np.reshape(R, (3, 3)), eq3(*s[cv.ETA]), atol=1e-15)
    eta = rng.uniform(-3.0, 3.0, (50, 3))
    R = rotation_matrix(eta)
    assert R.shape == (50, 3, 3)
    for i in range(50):
        np.testing.assert_allclose(R[i], eq3(*eta[i]), atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(eta[0]), eq3(*eta[0]), atol=1e-15)


def test_the_kernel_observes_eq3():
    """The env's rotation entry (R_IB row by row, float32) of start states within the tilt limit."""
    env = gym.make("quadenv/Hover-v0").unwrapped
    rows = env.observation_layout["rotation"]
    rng = np.random.default_rng(1)
    for _ in range(20):
        state = hover_state((0.0, 0.0, 1.0))
        state[cv.ETA] = rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), rng.uniform(-3.1, 3.1)
        obs, _ = env.reset(seed=0, options={"state": state})
        np.testing.assert_allclose(obs[rows].reshape(3, 3), eq3(*state[cv.ETA]), atol=1e-7)


def test_table_1_gives_the_documented_actuator_limits():
    """QuadParams' docstring: 880 rad/s is a thrust-to-weight ratio of 2.01."""
    params = QuadParams()
    assert params.max_thrust == pytest.approx(4 * 2.980e-6 * 880.0**2, rel=1e-15)  # 9.231 N
    assert params.thrust_to_weight == pytest.approx(2.01, abs=0.005)
    assert params.max_roll_torque == pytest.approx(0.225 * 2.980e-6 * 880.0**2, rel=1e-15)
    assert params.max_yaw_torque == pytest.approx(2 * 1.140e-7 * 880.0**2, rel=1e-15)


@pytest.mark.parametrize("params", PARAMS)
def test_actuator_limits_are_the_closed_forms_everywhere(params):
    nominal = params.as_tuple()
    thrusts, spans = closed_forms(params)
    limits = (params.min_thrust, params.max_thrust)
    for got in (thrust_range(nominal), limits, action_thrust_range(params)):
        assert tuple(got) == pytest.approx(thrusts, rel=1e-14)
    for got in (torque_spans(nominal), torque_max(params),
                (params.max_roll_torque, params.max_pitch_torque, params.max_yaw_torque)):  # fmt: skip
        assert tuple(got) == pytest.approx(spans, rel=1e-14)


@pytest.mark.parametrize("params", PARAMS)
def test_thrust_torque_decoding_is_the_documented_mapping(params):
    """T = T_min + (a_0 + 1) / 2 (T_max - T_min), tau = a_1:4 tau_max (quadenv.sim.actions), by the
    helpers and by the kernel's own copy."""
    nominal = params.as_tuple()
    (t_min, t_max), spans = closed_forms(params)
    for a in (-1.0, -0.3, 0.0, 0.77, 1.0):
        action = (a, a, -0.5 * a, 0.25 * a)
        expected = (t_min + 0.5 * (a + 1.0) * (t_max - t_min), *np.multiply(action[1:], spans))
        for got in ((thrust_from_unit(a, nominal), *torques_from_unit(*action[1:], nominal)),
                    kernel._thrust_torque_wrench(action, nominal)):  # fmt: skip
            assert got == pytest.approx(expected, rel=1e-14, abs=1e-15)


def test_an_env_s_rotor_speeds_give_the_decoded_wrench():
    """A thrust_torque env's rotor speeds (info, no motor lag) give back, by Eqs. 7-8 with E2,
    the wrench its actions ask for, where the mixer need not saturate."""
    p = QuadParams()
    (t_min, t_max), spans = closed_forms(p)
    env = gym.make("quadenv/Hover-v0", action_mode="thrust_torque").unwrapped
    env.reset(seed=0)
    for action in ((0.0, 0.0, 0.0, 0.0), (0.1, 0.2, -0.1, 0.3), (-0.2, -0.05, 0.15, -0.4)):
        _, _, _, _, info = env.step(np.array(action, np.float32))
        u = np.asarray(info["rotor_speeds"]) ** 2
        wrench = (p.k * u.sum(), p.l * p.k * (u[3] - u[1]), p.l * p.k * (u[2] - u[0]),
                  p.b * (-u[0] + u[1] - u[2] + u[3]))  # fmt: skip
        a = np.float32(action).astype(float)
        expected = (t_min + 0.5 * (a[0] + 1.0) * (t_max - t_min), *(a[1:] * spans))
        assert wrench == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_model_tuples_read_every_field_in_order():
    rows = np.arange(3.0 * (MODEL_SIZE + 2)).reshape(3, MODEL_SIZE + 2)
    expected = tuple(rows[1, 2:])
    assert model_row(rows, 1, 2) == expected
    assert model_tuple(rows.ravel(), MODEL_SIZE + 2 + 2) == expected
    assert load_params(rows[:, 2:].copy(), 1) == expected
    assert model_strided(rows.T.ravel(), 2 * 3 + 1, 3) == expected
    fconf = np.zeros(sim_rows.CONF_LAYOUT.size)
    fconf[sim_rows.CONF_LAYOUT.slice("nominal")] = PARAMS[1].as_array()
    assert blocks.nominal_params(fconf) == PARAMS[1].as_tuple()


def test_mixer_inverse_inverts_the_wrench():
    from quadenv.sim.rotors import rotor_wrench

    omega = np.random.default_rng(1).uniform(100.0, 880.0, (20, 4))
    u = mixer_inverse(rotor_wrench(omega))
    np.testing.assert_allclose(u, omega * omega, rtol=1e-12)


def test_state_slices_start_where_the_indices_say():
    assert cv.POS == slice(cv.X, cv.Z + 1) and cv.ETA == slice(cv.PHI, cv.PSI + 1)
    assert cv.VEL == slice(cv.VX, cv.VZ + 1) and cv.RATES == slice(cv.P, cv.R + 1)
    s = hover_state((1.0, 2.0, 3.0), yaw=0.5)
    assert tuple(s[cv.POS]) == (1.0, 2.0, 3.0) and s[cv.PSI] == 0.5


def test_rotor_positions_are_where_eq8_s_torques_put_the_rotors():
    """Each rotor's thrust alone, at l * ROTOR_POSITIONS_B[i] along body z, has the moment
    r x F that Eqs. 7-8 give for it; the ground effect's heights are those positions' heights."""
    p = QuadParams()
    vehicle = p.as_tuple()
    for i, position in enumerate(cv.ROTOR_POSITIONS_B):
        u = tuple(1e5 if j == i else 0.0 for j in range(cv.NUM_ROTORS))
        thrust, tau_phi, tau_theta, _ = wrench_from_squares(u, u, vehicle)
        moment = np.cross(p.l * np.asarray(position), [0.0, 0.0, thrust])
        np.testing.assert_allclose([tau_phi, tau_theta, moment[2]], moment, rtol=1e-12, atol=1e-15)
        assert abs(moment[0]) + abs(moment[1]) > 0.0
    R = eq3(0.3, -0.2, 0.7)
    z, floor, radius = 0.4, 0.1, 0.05
    heights = z + p.l * (np.asarray(cv.ROTOR_POSITIONS_B) @ R.T)[:, 2] - floor
    expected = 1.0 / (1.0 - (radius / (4.0 * heights)) ** 2)
    factors = ground_factors(z, R[2, 0], R[2, 1], p.l, floor, radius)
    np.testing.assert_allclose(factors, expected, rtol=1e-12)
