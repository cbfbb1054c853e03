"""The feed-forward of Section 5 (Eqs. 25-27 with E7 and E8), checked against the forward model.

The inversion is right when the model, driven by its output, does what was asked: the thrust
along the commanded body z gives the wanted acceleration (Eq. 25), and the torques give the
commanded angular accelerations through the Newton-Euler equations (independent of the
Euler-Lagrange form the inversion uses).
"""

from __future__ import annotations

import numpy as np
import pytest

from quadenv.baselines.inversion import (
    attitude_and_thrust,
    attitude_derivatives,
    feedforward,
    feedforward_rotor_speeds,
)
from quadenv.baselines.trajectory import JounceLeg, TrajectorySample
from quadenv.sim.dynamics import rotation_matrix, state_derivative
from quadenv.sim.lagrange import C_matrix, J_matrix, W_eta, eta_ddot_from_body
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import mix

P = QuadParams()


def random_d(rng, n):
    return rng.normal(0.0, 3.0, (n, 3))


def test_corrected_eq26_points_the_thrust_along_d():
    rng = np.random.default_rng(0)
    d = random_d(rng, 200)
    psi = rng.uniform(-np.pi, np.pi, 200)
    phi, theta, thrust = attitude_and_thrust(d, psi, P)
    D = d + np.array([0.0, 0.0, P.g])
    R = rotation_matrix(np.stack([phi, theta, psi], axis=-1))
    # R e_3 = D / |D| and T = m |D|: the thrust gives exactly the wanted acceleration (Eq. 25).
    np.testing.assert_allclose(R[:, :, 2], D / np.linalg.norm(D, axis=-1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(thrust, P.m * np.linalg.norm(D, axis=-1), rtol=1e-12)


def test_printed_phi_is_too_small_by_about_g_near_hover():
    # E8: the printed formula divides by |D|^2 instead of |D|.
    d = np.array([[0.0, -0.05, 0.0]])
    phi_c, _, _ = attitude_and_thrust(d, 0.0, P, "corrected")
    phi_p, _, _ = attitude_and_thrust(d, 0.0, P, "paper")
    assert phi_c[0] / phi_p[0] == pytest.approx(P.g, rel=1e-3)
    # theta is the same in both
    d = np.array([[0.3, 0.2, -0.1]])
    assert attitude_and_thrust(d, 0.4, P, "corrected")[1] == pytest.approx(
        attitude_and_thrust(d, 0.4, P, "paper")[1]
    )


@pytest.mark.parametrize("formula", ["corrected", "paper"])
def test_analytic_angle_rates_match_difference_quotients(formula):
    # A smooth d(t) with non-trivial first and second derivatives on all three axes.
    def d_of(t):
        return np.stack(
            [1.5 * np.sin(1.3 * t), -2.0 * np.cos(0.7 * t) + 0.5, 0.8 * np.sin(2.1 * t + 0.3)], axis=-1
        )

    def d1(t):
        return np.stack(
            [
                1.5 * 1.3 * np.cos(1.3 * t),
                2.0 * 0.7 * np.sin(0.7 * t),
                0.8 * 2.1 * np.cos(2.1 * t + 0.3),
            ],
            -1,
        )

    def d2(t):
        return np.stack(
            [
                -1.5 * 1.69 * np.sin(1.3 * t),
                2.0 * 0.49 * np.cos(0.7 * t),
                -0.8 * 4.41 * np.sin(2.1 * t + 0.3),
            ],
            -1,
        )

    t = np.linspace(0, 5, 101)
    psi = 0.6
    h = 1e-5
    phi1, theta1, phi2, theta2 = attitude_derivatives(d_of(t), d1(t), d2(t), psi, P, formula)

    def angles(tt):
        phi, theta, _ = attitude_and_thrust(d_of(tt), psi, P, formula)
        return phi, theta

    (pp, tp), (p0, t0), (pm, tm) = angles(t + h), angles(t), angles(t - h)
    np.testing.assert_allclose(phi1, (pp - pm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(theta1, (tp - tm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(phi2, (pp - 2 * p0 + pm) / h**2, atol=2e-4)
    np.testing.assert_allclose(theta2, (tp - 2 * t0 + tm) / h**2, atol=2e-4)


def test_feedforward_makes_the_model_do_what_was_planned():
    # A fast 3-D leg, so that the angles and their rates are far from zero.
    leg = JounceLeg((0.0, 0.0, 0.0), (2.0, -1.5, 1.0), b=0.3, c=0.2)
    t = np.linspace(0.0, leg.t_end, 57)
    ref = leg.sample(t)
    ff = feedforward(ref, P, psi=0.3)
    nu = np.einsum("nij,nj->ni", W_eta(ff.eta), ff.eta_dot)  # body rates of the planned motion
    state = np.concatenate([ref.position, ff.eta, ref.velocity, nu], axis=1)
    omega = mix(ff.wrench, P)
    # Eq. 24 is feasible here, so the mixer realises the wrench exactly.
    assert np.all(omega < P.omega_max) and np.all(omega > P.omega_min)
    deriv = state_derivative(state, omega, P, gyroscopic=False)  # the feed-forward neglects Gamma
    np.testing.assert_allclose(deriv[:, 6:9], ref.acceleration, atol=1e-10)
    np.testing.assert_allclose(deriv[:, 3:6], ff.eta_dot, atol=1e-12)
    eta_ddot = eta_ddot_from_body(ff.eta, nu, deriv[:, 9:12])
    np.testing.assert_allclose(eta_ddot, ff.eta_ddot, atol=1e-9)
    assert np.abs(ff.eta_ddot).max() > 0.05  # the check is not vacuous


def test_generalised_torque_as_body_torque_would_miss_the_plan():
    # E7: the body torque is W_eta^-T (J eta_ddot + C eta_dot). Used directly as the body torque,
    # the generalised torque J eta_ddot + C eta_dot gives other angular accelerations once the
    # vehicle is tilted on both axes.
    leg = JounceLeg((0.0, 0.0, 0.0), (2.0, -1.5, 1.0), b=0.3)
    ref = leg.sample(np.array([0.15, 0.3, 0.45]))
    ff = feedforward(ref, P, psi=0.3)
    generalised = np.einsum("nij,nj->ni", J_matrix(ff.eta, P), ff.eta_ddot) + np.einsum(
        "nij,nj->ni", C_matrix(ff.eta, ff.eta_dot, P), ff.eta_dot
    )
    nu = np.einsum("nij,nj->ni", W_eta(ff.eta), ff.eta_dot)
    state = np.concatenate([ref.position, ff.eta, ref.velocity, nu], axis=1)
    wrong = np.concatenate([ff.wrench[:, :1], generalised], axis=1)
    deriv = state_derivative(state, mix(wrong, P), P, gyroscopic=False)
    miss = eta_ddot_from_body(ff.eta, nu, deriv[:, 9:12]) - ff.eta_ddot
    assert np.abs(miss).max() > 0.01 * np.abs(ff.eta_ddot).max()


def test_hover_reference_gives_hover():
    zero = np.zeros((1, 3))
    ref = TrajectorySample(zero, zero, zero, zero, zero)
    np.testing.assert_allclose(feedforward(ref, P).wrench, [[P.m * P.g, 0, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(
        feedforward_rotor_speeds(ref, P), np.full((1, 4), P.hover_omega), rtol=1e-12
    )


def test_drag_compensation_eq27():
    # At constant velocity the thrust must balance the drag: theta = atan(Ax v / (m g)).
    v = 0.5
    zero = np.zeros((1, 3))
    ref = TrajectorySample(zero, np.array([[v, 0.0, 0.0]]), zero, zero, zero)
    ff = feedforward(ref, P)
    assert ff.eta[0, 1] == pytest.approx(np.arctan2(P.Ax * v / P.m, P.g), rel=1e-12)


def test_bad_formula_raises():
    with pytest.raises(ValueError, match="phi_formula"):
        attitude_and_thrust(np.zeros(3), 0.0, P, "printed")
