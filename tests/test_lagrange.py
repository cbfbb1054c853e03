"""The Euler-Lagrange form (Eqs. 12, 16-20) against Newton-Euler, finite differences and the
identities it must satisfy; the printed forms of errata E4, E6 and E7 shown to be wrong."""

from __future__ import annotations

import numpy as np
import pytest

from quadenv.sim import lagrange as lg
from quadenv.sim.dynamics import state_derivative
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import rotor_wrench

PARAMS = [QuadParams(), QuadParams(Iyy=6.0e-3)]  # Table 1 (Ixx = Iyy) and an asymmetric body
IDS = ["table1", "asymmetric"]


def matvec(A, x):
    return np.einsum("...ij,...j->...i", A, x)


def relative_rows(a, b):
    """|a - b| / |b| per row."""
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)


def random_flight(n=1000, seed=0):
    """States with |phi|, |theta| <= 75 degrees (cos theta >= 0.26), rates up to 5 rad/s, rotor
    speeds over the whole range."""
    rng = np.random.default_rng(seed)
    states = np.zeros((n, 12))
    states[:, 0:3] = rng.normal(size=(n, 3))
    states[:, 3:5] = rng.uniform(-1.3, 1.3, (n, 2))
    states[:, 5] = rng.uniform(-np.pi, np.pi, n)
    states[:, 6:9] = rng.normal(size=(n, 3))
    states[:, 9:12] = rng.uniform(-5.0, 5.0, (n, 3))
    omegas = rng.uniform(0.0, 880.0, (n, 4))
    return states, omegas


def newton_euler(states, omegas, params, form="corrected"):
    """eta_ddot from Newton-Euler's body-rate derivative through Eq. 12."""
    nu_dot = state_derivative(states, omegas, params)[:, 9:12]
    return lg.eta_ddot_from_body(states[:, 3:6], states[:, 9:12], nu_dot, form=form)


def euler_rates(states):
    return matvec(lg.W_eta_inv(states[:, 3:6]), states[:, 9:12])


@pytest.mark.parametrize("params", PARAMS, ids=IDS)
def test_newton_euler_equals_euler_lagrange(params):
    states, omegas = random_flight()
    eta, nu = states[:, 3:6], states[:, 9:12]
    tau_B = rotor_wrench(omegas, params)[:, 1:]
    gamma = lg.gyroscopic_torque(nu, omegas, params)
    el = lg.eta_ddot(eta, euler_rates(states), tau_B, params, gamma=gamma)
    ne = newton_euler(states, omegas, params)
    assert np.max(relative_rows(el, ne)) < 1e-9
    assert np.median(np.linalg.norm(ne, axis=1)) > 10.0  # large accelerations, not a trivial check


@pytest.mark.parametrize("params", PARAMS, ids=IDS)
def test_printed_forms_differ_materially(params):
    states, omegas = random_flight(seed=1)
    eta, nu = states[:, 3:6], states[:, 9:12]
    eta_dot = euler_rates(states)
    tau_B = rotor_wrench(omegas, params)[:, 1:]
    gamma = lg.gyroscopic_torque(nu, omegas, params)
    ne = newton_euler(states, omegas, params)

    # E4: the printed d/dt(W_eta^-1) in Eq. 12.
    printed = lg.W_eta_inv_dot(eta, eta_dot, form="paper")
    assert np.max(np.abs(printed - lg.W_eta_inv_dot(eta, eta_dot))) > 1.0
    assert np.median(relative_rows(newton_euler(states, omegas, params, form="paper"), ne)) > 0.02

    # E6: Eq. 20 with the generalised force fixed but the printed C_21.
    C_printed = lg.C_matrix(eta, eta_dot, params, form="paper")
    assert np.max(np.abs(C_printed - lg.C_matrix(eta, eta_dot, params))) > 1e-3
    W_T = np.swapaxes(lg.W_eta(eta), -1, -2)
    rhs = matvec(W_T, tau_B - gamma) - matvec(C_printed, eta_dot)
    with_printed_C = np.linalg.solve(lg.J_matrix(eta, params), rhs[..., None])[..., 0]
    assert np.median(relative_rows(with_printed_C, ne)) > 5e-3
    assert np.max(relative_rows(with_printed_C, ne)) > 0.5

    # E7 (and E6): Eq. 20 as printed, tau_B as the generalised force, no rotor term.
    paper = lg.eta_ddot(eta, eta_dot, tau_B, params, form="paper")
    assert np.median(relative_rows(paper, ne)) > 0.2


def test_printed_forms_agree_when_level_without_rotor_term():
    # At phi = theta = 0, W_eta = 1 and S_phi = 0: E6 and E7 make no difference there, which is why
    # hover-centred simulations hide them.
    rng = np.random.default_rng(2)
    eta = np.zeros((50, 3))
    eta[:, 2] = rng.uniform(-3, 3, 50)
    eta_dot = rng.uniform(-3, 3, (50, 3))
    tau = rng.normal(0, 0.05, (50, 3))
    np.testing.assert_allclose(
        lg.eta_ddot(eta, eta_dot, tau, form="paper"), lg.eta_ddot(eta, eta_dot, tau), rtol=1e-12
    )


def central_difference(f, x0, direction, h):
    return (f(x0 + h * direction) - f(x0 - h * direction)) / (2 * h)


def test_W_eta_inv_dot_is_the_time_derivative_of_W_eta_inv():
    # Along eta(t) = eta0 + v t + a t^2 / 2: d/dt W_eta^-1(eta(t)) at t = 0 depends on v only.
    rng = np.random.default_rng(3)
    for _ in range(50):
        eta0 = np.r_[rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3)]
        v, a = rng.uniform(-3, 3, 3), rng.uniform(-10, 10, 3)
        h = 1e-5
        numeric = (
            lg.W_eta_inv(eta0 + v * h + a * h**2 / 2) - lg.W_eta_inv(eta0 - v * h + a * h**2 / 2)
        ) / (2 * h)
        exact = lg.W_eta_inv_dot(eta0, v)
        np.testing.assert_allclose(exact, numeric, rtol=1e-6, atol=1e-6 * np.abs(numeric).max())
        assert np.abs(lg.W_eta_inv_dot(eta0, v, form="paper") - numeric).max() > 1e-3


def test_W_eta_inv_dot_entry_2_3_is_minus_phi_dot_cos_phi():
    # W_eta^-1[1, 2] = -S_phi, so its derivative is -phi_dot C_phi (our copy of the paper prints
    # -theta_dot C_phi there); both forms of the code have the right entry.
    eta, eta_dot = np.array([0.4, -0.3, 1.0]), np.array([1.5, -2.0, 0.7])
    for form in lg.FORMS:
        entry = lg.W_eta_inv_dot(eta, eta_dot, form=form)[1, 2]
        assert entry == pytest.approx(-1.5 * np.cos(0.4), rel=1e-14)
        assert abs(entry - 2.0 * np.cos(0.4)) > 1.0


@pytest.mark.parametrize("params", PARAMS, ids=IDS)
def test_J_is_W_transpose_I_W(params):
    rng = np.random.default_rng(4)
    eta = rng.uniform(-1.5, 1.5, (200, 3))
    W = lg.W_eta(eta)
    expected = np.swapaxes(W, -1, -2) @ (params.inertia[:, None] * W)
    np.testing.assert_allclose(lg.J_matrix(eta, params), expected, rtol=1e-13, atol=1e-18)


@pytest.mark.parametrize("params", PARAMS, ids=IDS)
def test_rotational_energy_in_both_frames_E5(params):
    states, _ = random_flight(n=200, seed=5)
    nu = states[:, 9:12]
    body = 0.5 * np.sum(params.inertia * nu**2, axis=1)
    np.testing.assert_allclose(
        lg.rotational_energy(states[:, 3:6], euler_rates(states), params), body, rtol=1e-12
    )


@pytest.mark.parametrize("params", PARAMS, ids=IDS)
def test_C_eta_dot_is_the_coriolis_vector(params):
    # Eq. 18: C eta_dot = d/dt(J) eta_dot - 1/2 d/deta (eta_dot^T J eta_dot), by differences in eta.
    rng = np.random.default_rng(6)
    h = 1e-6
    basis = np.eye(3)
    for _ in range(50):
        eta = np.r_[rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3)]
        eta_dot = rng.uniform(-4, 4, 3)

        def J(x):
            return lg.J_matrix(x, params)

        def quadratic(x, eta_dot=eta_dot):
            return eta_dot @ J(x) @ eta_dot

        J_dot = central_difference(J, eta, eta_dot, h)
        gradient = np.array([central_difference(quadratic, eta, e, h) for e in basis])
        expected = J_dot @ eta_dot - 0.5 * gradient
        got = lg.C_matrix(eta, eta_dot, params) @ eta_dot
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-8 * np.abs(expected).max())
    printed = lg.C_matrix(eta, eta_dot, params, form="paper") @ eta_dot
    assert np.abs(printed - expected).max() > 1e-3 * np.abs(expected).max()


def test_det_W_eta_is_cos_theta_E1():
    rng = np.random.default_rng(7)
    eta = rng.uniform(-3, 3, (500, 3))
    np.testing.assert_allclose(np.linalg.det(lg.W_eta(eta)), np.cos(eta[:, 1]), atol=1e-14)
    np.testing.assert_allclose(
        lg.W_eta(eta) @ lg.W_eta_inv(eta), np.broadcast_to(np.eye(3), (500, 3, 3)), atol=1e-9
    )


@pytest.mark.parametrize("params", PARAMS, ids=IDS)
def test_body_torque_inverts_eta_ddot(params):
    rng = np.random.default_rng(8)
    eta = np.c_[rng.uniform(-1.2, 1.2, (300, 2)), rng.uniform(-3, 3, 300)]
    eta_dot = rng.uniform(-3, 3, (300, 3))
    wanted = rng.uniform(-20, 20, (300, 3))
    tau_B = lg.body_torque(eta, eta_dot, wanted, params)
    np.testing.assert_allclose(lg.eta_ddot(eta, eta_dot, tau_B, params), wanted, rtol=1e-9, atol=1e-9)


def test_gyroscopic_torque_by_hand():
    gamma = lg.gyroscopic_torque([1.0, -2.0, 3.0], [700.0, 600.0, 650.0, 580.0])
    w_gamma = 700.0 - 600.0 + 650.0 - 580.0
    np.testing.assert_allclose(gamma, 3.357e-5 * w_gamma * np.array([-2.0, -1.0, 0.0]), rtol=1e-14)


def test_form_is_checked():
    with pytest.raises(ValueError, match="form"):
        lg.W_eta_inv_dot(np.zeros(3), np.zeros(3), form="printed")
    with pytest.raises(ValueError, match="form"):
        lg.C_matrix(np.zeros(3), np.zeros(3), form="printed")
    with pytest.raises(ValueError, match="form"):
        lg.eta_ddot(np.zeros(3), np.zeros(3), np.zeros(3), form="printed")
