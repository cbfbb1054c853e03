"""The PD stabiliser (Eq. 23) and the integrated PD (Eqs. 29-30): laws, gains, stability.

The laws are checked through the model: driven by the controller, the vehicle's vertical
acceleration and angular accelerations are the ones the PD laws prescribe. Stability at hover is
checked on the linearised sampled loop (quadenv.baselines.tuning) and by flying it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadenv.baselines.controllers import (
    SHIPPED,
    TABLE2,
    TABLE3,
    IntegratedPD,
    StabiliserGains,
    attitude_pd,
    pd_stabiliser,
    position_demand,
)
from quadenv.baselines.trajectory import TrajectorySample
from quadenv.baselines.tuning import decay_rates, hover_jacobian, plant_variants, step_test
from quadenv.sim.dynamics import rotation_matrix, state_derivative
from quadenv.sim.lagrange import W_eta_inv
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import mix

P = QuadParams()


def hold(n=1):
    zero = np.zeros((n, 3))
    return TrajectorySample(zero, zero, zero, zero, zero)


def test_gain_tables():
    assert (TABLE2.z_p, TABLE2.z_d) == (1.5, 2.5)
    assert TABLE2.attitude_p == (6.0, 6.0, 6.0) and TABLE2.attitude_d == (1.75, 1.75, 1.75)
    assert TABLE3.position_p == (1.85, 8.55, 1.85)
    assert TABLE3.position_d == (0.75,) * 3 and TABLE3.position_dd == (1.0,) * 3
    assert TABLE3.attitude_p == (3.0,) * 3 and TABLE3.attitude_d == (0.75,) * 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        TABLE3.position_p = (1.0, 1.0, 1.0)


def test_bad_gains_raise():
    with pytest.raises(ValueError, match="z_p"):
        StabiliserGains(z_p=-1.0)
    with pytest.raises(ValueError, match="position_p"):
        dataclasses.replace(SHIPPED, position_p=(1.0, float("nan"), 1.0))
    with pytest.raises(ValueError, match="dt"):
        IntegratedPD(P, SHIPPED, dt=0.0)
    with pytest.raises(ValueError, match="phi_formula"):
        IntegratedPD(P, SHIPPED, dt=0.01, phi_formula="printed")
    with pytest.raises(ValueError, match="num_envs"):
        IntegratedPD(P, SHIPPED, dt=0.01, num_envs=0)


def test_stabiliser_at_hover_is_hover():
    w = pd_stabiliser(0.0, 0.0, np.zeros(3), np.zeros(3), P)
    np.testing.assert_allclose(w, [P.m * P.g, 0, 0, 0], atol=1e-15)


def test_stabiliser_altitude_law_holds_at_any_tilt():
    # Eq. 23's thrust divides by cos(phi) cos(theta), so the vertical acceleration is exactly
    # K_P (z_d - z) + K_D (z_d' - z') - A_z z' / m (drag) whatever the tilt.
    rng = np.random.default_rng(1)
    n = 50
    state = np.zeros((n, 12))
    state[:, 2] = rng.uniform(-0.5, 0.5, n)
    state[:, 3:5] = rng.uniform(-0.4, 0.4, (n, 2))
    state[:, 5] = rng.uniform(-1, 1, n)
    state[:, 6:9] = rng.uniform(-0.5, 0.5, (n, 3))
    state[:, 9:12] = rng.uniform(-0.2, 0.2, (n, 3))
    eta_dot = np.einsum("nij,nj->ni", W_eta_inv(state[:, 3:6]), state[:, 9:12])
    wrench = pd_stabiliser(state[:, 2], state[:, 8], state[:, 3:6], eta_dot, P, z_d=0.3)
    omega, saturated = mix(wrench, P, return_saturated=True)
    assert not saturated.any()
    deriv = state_derivative(state, omega, P)
    expected = TABLE2.z_p * (0.3 - state[:, 2]) - TABLE2.z_d * state[:, 8] - P.Az * state[:, 8] / P.m
    np.testing.assert_allclose(deriv[:, 8], expected, atol=1e-10)


def test_stabiliser_attitude_law_at_level():
    # At eta = 0 and rest, nu_dot = I^-1 tau = K_P (eta_d - eta) - K_D eta_dot per axis.
    eta = np.array([0.0, 0.0, 0.0])
    eta_d = np.array([0.1, -0.05, 0.2])
    wrench = pd_stabiliser(0.0, 0.0, eta, np.zeros(3), P, eta_d=eta_d)
    deriv = state_derivative(np.zeros(12), mix(wrench, P), P)
    np.testing.assert_allclose(deriv[9:12], 6.0 * eta_d, rtol=1e-10)


def test_attitude_pd_takes_the_short_way_round_in_yaw():
    tau = attitude_pd([0, 0, np.radians(179)], np.zeros(3), [0, 0, np.radians(-179)], np.zeros(3),
                      (1.0,) * 3, (0.0,) * 3, P)  # fmt: skip
    assert tau[2] == pytest.approx(-P.Izz * np.radians(2), rel=1e-9)


def test_eq29_demand():
    zero = np.zeros((1, 3))
    ref = TrajectorySample(
        np.array([[1.0, 2.0, 3.0]]),
        np.array([[0.1, 0.2, 0.3]]),
        np.array([[0.01, 0.02, 0.03]]),
        zero,
        zero,
    )
    d = position_demand(ref, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), TABLE3)
    np.testing.assert_allclose(
        d, [[1.85 + 0.075 + 0.01, 2 * 8.55 + 0.15 + 0.02, 3 * 1.85 + 0.225 + 0.03]]
    )


def test_integrated_pd_at_hover_is_hover():
    ctl = IntegratedPD(P, SHIPPED, dt=0.01, num_envs=3)
    for _ in range(3):
        w = ctl(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), hold(3))
        np.testing.assert_allclose(w, np.tile([P.m * P.g, 0, 0, 0], (3, 1)), atol=1e-14)


def test_integrated_pd_commands_the_eq26_attitude():
    # With the vehicle at the commanded attitude and at rest, the torques are zero and the thrust
    # points along d + g e_3: the command is Eq. 26 (corrected) of the Eq. 29 demand.
    ctl = IntegratedPD(P, SHIPPED, dt=0.01)
    ref = TrajectorySample(np.array([[0.2, -0.1, 0.05]]), *(np.zeros((1, 3)),) * 4)
    first = ctl(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), ref, acceleration=np.zeros(3))
    d = np.array(SHIPPED.position_p) * [0.2, -0.1, 0.05]
    D = d + np.array([0.0, 0.0, P.g])
    assert first[0, 0] == pytest.approx(P.m * np.linalg.norm(D), rel=1e-12)
    # The roll and pitch torques drive the attitude towards the one whose body z is D / |D|.
    ctl2 = IntegratedPD(P, SHIPPED, dt=0.01)
    from quadenv.baselines.inversion import attitude_and_thrust

    phi, theta, _ = attitude_and_thrust(d, 0.0, P)
    eta = np.array([phi, theta, 0.0])
    np.testing.assert_allclose(rotation_matrix(eta)[:, 2], D / np.linalg.norm(D), atol=1e-12)
    w = ctl2(np.zeros(3), np.zeros(3), eta, np.zeros(3), ref, acceleration=np.zeros(3))
    np.testing.assert_allclose(w[0, 1:], 0.0, atol=1e-15)


def test_acceleration_estimate_and_reset():
    ctl = IntegratedPD(P, TABLE3, dt=0.01, num_envs=2)
    zeros = np.zeros((2, 3))
    ctl(zeros, zeros, zeros, zeros, hold(2))
    v = np.array([[0.01, 0.0, 0.0], [0.0, 0.0, 0.02]])
    w = ctl(zeros, v, zeros, zeros, hold(2))
    # the difference quotient of the velocity (1 and 2 m/s^2) enters Eq. 29 with K_DD = 1
    ref = IntegratedPD(P, TABLE3, dt=0.01, num_envs=2)
    ref.set_memory(zeros, np.zeros((2, 2)))
    w2 = ref(zeros, v, zeros, zeros, hold(2), acceleration=v / 0.01)
    np.testing.assert_allclose(w, w2, rtol=1e-12)
    # a velocity jump no vehicle can make starts that env afresh (as an unannounced new episode)
    jump = IntegratedPD(P, TABLE3, dt=0.01, num_envs=1)
    jump(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), hold())
    w_jump = jump(np.zeros(3), [5.0, 0.0, 0.0], np.zeros(3), np.zeros(3), hold())
    fresh = IntegratedPD(P, TABLE3, dt=0.01, num_envs=1)
    np.testing.assert_allclose(
        w_jump, fresh(np.zeros(3), [5.0, 0.0, 0.0], np.zeros(3), np.zeros(3), hold())
    )
    # reset(mask) clears only the masked env
    ctl.reset(np.array([True, False]))
    assert list(ctl._fresh) == [True, False]


def test_batched_controller_equals_single_ones():
    rng = np.random.default_rng(5)
    n = 4
    batch = IntegratedPD(P, SHIPPED, dt=0.01, num_envs=n)
    singles = [IntegratedPD(P, SHIPPED, dt=0.01) for _ in range(n)]
    for _ in range(3):
        pos, vel = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        eta, eta_dot = rng.normal(0, 0.2, (n, 3)), rng.normal(0, 0.2, (n, 3))
        ref = TrajectorySample(*(rng.normal(size=(n, 3)) for _ in range(5)))
        wb = batch(pos, vel, eta, eta_dot, ref)
        for i, ctl in enumerate(singles):
            ref_i = TrajectorySample(*(getattr(ref, f.name)[i : i + 1] for f in dataclasses.fields(ref)))
            np.testing.assert_allclose(
                wb[i], ctl(pos[i], vel[i], eta[i], eta_dot[i], ref_i)[0], rtol=1e-12
            )


# Stability at hover ---------------------------------------------------------------------------
def test_hover_linearisation_splits_into_the_four_axes():
    jac = hover_jacobian(SHIPPED)
    blocks = [[0, 6, 4, 10, 12, 16], [1, 7, 3, 9, 13, 15], [2, 8, 14], [5, 11]]
    mask = np.zeros_like(jac, dtype=bool)
    for idx in blocks:
        mask[np.ix_(idx, idx)] = True
    assert np.abs(jac[~mask]).max() < 1e-8

    # the eigenvalues of the blocks are those of the whole loop
    def spectrum(values):
        return np.sort_complex(np.round(values.real, 6) + 1j * np.round(np.abs(values.imag), 6))

    whole = spectrum(np.linalg.eigvals(jac))
    parts = spectrum(np.concatenate([np.linalg.eigvals(jac[np.ix_(i, i)]) for i in blocks]))
    np.testing.assert_allclose(whole, parts, atol=1e-5)


def test_e12_table3_y_is_unstable_with_the_corrected_phi_only():
    corrected = decay_rates(TABLE3, phi_formula="corrected")
    paper = decay_rates(TABLE3, phi_formula="paper")
    assert corrected["y"] < -0.3  # diverges, e-folding in under 3 s
    assert paper["y"] > 0.1  # the printed phi scales the y loop gain by 1/|D| ~ 1/g
    assert corrected["x"] == pytest.approx(paper["x"])  # theta is the same in both
    # the y loop with the corrected phi is the x loop: stable with x's gains
    symmetric = dataclasses.replace(TABLE3, position_p=(1.85, 1.85, 1.85))
    assert decay_rates(symmetric)["y"] == pytest.approx(corrected["x"], rel=1e-6)


def test_table3_z_with_k_dd_1_is_marginal_in_a_sampled_loop():
    # d_z feeds back the measured acceleration, which the previous thrust made: with K_z,DD = 1 the
    # sampled loop has a pole near -1 (an alternating thrust command), slightly outside.
    rates = decay_rates(TABLE3, phi_formula="paper")
    assert -1.0 < rates["z"] < 0.0
    lower = dataclasses.replace(TABLE3, position_dd=(1.0, 1.0, 0.5))
    assert decay_rates(lower, phi_formula="paper")["z"] > 0.3


def test_shipped_gains_are_stable_on_every_plant_variant():
    for name, plant in plant_variants().items():
        rates = decay_rates(SHIPPED, plant=plant)
        assert min(rates.values()) > 1.0, (name, rates)


def test_shipped_gains_fly_a_step_without_saturating():
    assert step_test(SHIPPED)
    assert not step_test(TABLE3)
