"""Each equation has one implementation: the shared helpers agree bit for bit with the env kernel's
own copies (which will call them), with QuadParams' properties and with the numpy wrappers."""

from __future__ import annotations

import numpy as np
import pytest

from quadenv import conventions as cv
from quadenv.actions import thrust_range as action_thrust_range
from quadenv.actions import torque_max
from quadenv.dynamics import hover_state, rotation_from_sincos, rotation_matrix, sincos_angles
from quadenv.envs import kernel as kn
from quadenv.params import MODEL_SIZE, QuadParams
from quadenv.rotors import (
    load_params,
    mixer_inverse,
    model_row,
    model_strided,
    model_tuple,
    thrust_from_unit,
    thrust_range,
    torque_spans,
    torques_from_unit,
)

PARAMS = [
    QuadParams(),
    QuadParams(omega_min=123.456789, omega_max=987.654321, k=3.1234567e-6, b=1.2345e-7, l=0.2345678),
]


def test_rotation_from_sincos_is_the_kernels_attitude_and_rotation_matrix():
    rng = np.random.default_rng(0)
    for _ in range(200):
        s = np.zeros(12)
        s[cv.ETA] = rng.uniform(-3.0, 3.0, 3)
        sc = sincos_angles(tuple(s))
        R = rotation_from_sincos(sc)  # against Eq. 3 evaluated by numpy's matrix product
        rz = np.array([[sc[5], -sc[4], 0.0], [sc[4], sc[5], 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[sc[3], 0.0, sc[2]], [0.0, 1.0, 0.0], [-sc[2], 0.0, sc[3]]])
        rx = np.array([[1.0, 0.0, 0.0], [0.0, sc[1], -sc[0]], [0.0, sc[0], sc[1]]])
        np.testing.assert_allclose(np.reshape(R, (3, 3)), rz @ ry @ rx, atol=1e-15)
    assert kn.rotation_from_sincos is rotation_from_sincos  # the kernel's R_IB is this one
    eta = rng.uniform(-3.0, 3.0, (50, 3))
    R = rotation_matrix(eta)
    for i in range(50):
        e = eta[i]
        sc = (np.sin(e[0]), np.cos(e[0]), np.sin(e[1]), np.cos(e[1]), np.sin(e[2]), np.cos(e[2]))
        assert tuple(R[i].ravel()) == rotation_from_sincos(sc)
    assert np.array_equal(rotation_matrix(eta[0]), R[0])


@pytest.mark.parametrize("params", PARAMS)
def test_actuator_limits_have_one_home(params):
    nom = params.as_tuple()
    t_min, t_max = thrust_range(nom)
    assert (t_min, t_max) == (params.min_thrust, params.max_thrust) == action_thrust_range(params)
    spans = torque_spans(nom)
    assert spans == (params.max_roll_torque, params.max_pitch_torque, params.max_yaw_torque)
    assert np.array_equal(torque_max(params), spans)
    for a in (-1.0, -0.3, 0.0, 0.77, 1.0):
        assert thrust_from_unit(a, nom) == t_min + 0.5 * (a + 1.0) * (t_max - t_min)
        action = (a, a, -0.5 * a, 0.25 * a)
        assert (thrust_from_unit(a, nom), *torques_from_unit(*action[1:], nom)) == (
            kn._thrust_torque_wrench(action, nom)
        )


def test_model_tuples_read_every_field_in_order():
    rows = np.arange(3.0 * (MODEL_SIZE + 2)).reshape(3, MODEL_SIZE + 2)
    expected = tuple(rows[1, 2:])
    assert model_row(rows, 1, 2) == expected
    assert model_tuple(rows.ravel(), MODEL_SIZE + 2 + 2) == expected
    assert load_params(rows[:, 2:].copy(), 1) == expected
    assert model_strided(rows.T.ravel(), 2 * 3 + 1, 3) == expected
    fconf = np.zeros(kn.CONF_LAYOUT.size)
    fconf[kn.CONF_LAYOUT.slice("nominal")] = PARAMS[1].as_array()
    assert kn.nominal_params(fconf) == PARAMS[1].as_tuple()


def test_mixer_inverse_inverts_the_wrench():
    from quadenv.rotors import rotor_wrench

    omega = np.random.default_rng(1).uniform(100.0, 880.0, (20, 4))
    u = mixer_inverse(rotor_wrench(omega))
    np.testing.assert_allclose(u, omega * omega, rtol=1e-12)


def test_state_slices_start_where_the_indices_say():
    assert cv.POS == slice(cv.X, cv.Z + 1) and cv.ETA == slice(cv.PHI, cv.PSI + 1)
    assert cv.VEL == slice(cv.VX, cv.VZ + 1) and cv.RATES == slice(cv.P, cv.R + 1)
    s = hover_state((1.0, 2.0, 3.0), yaw=0.5)
    assert tuple(s[cv.POS]) == (1.0, 2.0, 3.0) and s[cv.PSI] == 0.5
