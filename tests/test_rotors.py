"""Rotor forces and torques (Eqs. 6-8 with the yaw sign of erratum E2) and the Eq. 24 mixer.

Expected values are worked out by hand from the rotor layout that Eq. 8's torques imply: rotor 1
on +x, 2 on -y, 3 on -x, 4 on +y; rotors 1 and 3 spin one way, 2 and 4 the other.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quadenv.sim.dynamics import hover_state, state_derivative
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import SATURATION_POLICY, mix, mixer_inverse, rotor_wrench

P = QuadParams()
H = P.hover_omega
K, L, B = 2.980e-6, 0.225, 1.140e-7  # Table 1
D = 20.0  # a speed change [rad/s]
PARAMS = [QuadParams(), QuadParams(omega_min=200.0, omega_max=800.0, m=0.6)]


def test_hover_each_rotor_carries_a_quarter_of_the_weight():
    T, tau_phi, tau_theta, tau_psi = rotor_wrench([H, H, H, H])
    assert T == pytest.approx(0.468 * 9.81, rel=1e-14)
    # The printed Eq. 8 (yaw torque = plain sum of the rotor torques) would give 4 b H^2 here.
    assert (tau_phi, tau_theta, tau_psi) == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(mixer_inverse([0.468 * 9.81, 0, 0, 0]), [H**2] * 4, rtol=1e-14)


def test_roll_sign():
    # Raise w4, lower w2: tau_phi = l k ((H + D)^2 - (H - D)^2) = 4 l k H D.
    w = np.array([H, H - D, H, H + D])
    T, tau_phi, tau_theta, tau_psi = rotor_wrench(w)
    assert tau_phi == pytest.approx(4 * L * K * H * D, rel=1e-12)
    assert tau_phi > 0 and tau_theta == 0.0
    assert tau_psi == pytest.approx(2 * B * D**2, rel=1e-9)  # the 2-4 pair speeds up on average
    accel = state_derivative(hover_state(), w)
    assert accel[9] == pytest.approx(4 * L * K * H * D / 4.856e-3, rel=1e-12)  # p_dot > 0
    assert accel[9] > 0 and accel[10] == 0.0


def test_pitch_sign():
    # Raise w3, lower w1: tau_theta = 4 l k H D > 0.
    w = np.array([H - D, H, H + D, H])
    T, tau_phi, tau_theta, tau_psi = rotor_wrench(w)
    assert tau_theta == pytest.approx(4 * L * K * H * D, rel=1e-12)
    assert tau_phi == 0.0
    assert tau_psi == pytest.approx(-2 * B * D**2, rel=1e-9)
    accel = state_derivative(hover_state(), w)
    assert accel[10] == pytest.approx(4 * L * K * H * D / 4.856e-3, rel=1e-12)  # q_dot > 0
    assert accel[9] == 0.0


def test_yaw_sign_erratum_E2():
    # Rotors 2 and 4 up, 1 and 3 down: tau_psi = b (2 (H + D)^2 - 2 (H - D)^2) = 8 b H D > 0.
    w = np.array([H - D, H + D, H - D, H + D])
    T, tau_phi, tau_theta, tau_psi = rotor_wrench(w)
    assert tau_psi == pytest.approx(8 * B * H * D, rel=1e-12)
    assert T == pytest.approx(K * (4 * H**2 + 4 * D**2), rel=1e-14)
    assert tau_phi == 0.0 and tau_theta == 0.0
    accel = state_derivative(hover_state(), w)
    assert accel[11] == pytest.approx(8 * B * H * D / 8.801e-3, rel=1e-12)  # r_dot > 0


def test_mixer_uses_the_same_yaw_sign():
    # A positive yaw command speeds up rotors 2 and 4 (Eq. 24), which rotor_wrench turns into a
    # positive yaw torque: forward model and mixer agree.
    w = mix([0.468 * 9.81, 0.0, 0.0, 0.01])
    assert w[1] == w[3] > H > w[0] == w[2]
    assert rotor_wrench(w)[3] == pytest.approx(0.01, rel=1e-12)


def test_batched_shapes():
    w = np.full((5, 4), H)
    assert rotor_wrench(w).shape == (5, 4)
    assert mix(rotor_wrench(w)).shape == (5, 4)
    assert mixer_inverse(rotor_wrench(w)).shape == (5, 4)
    out, saturated = mix(np.zeros((3, 4)), return_saturated=True)
    assert out.shape == (3, 4) and saturated.shape == (3,) and saturated.dtype == np.bool_


def test_input_errors_name_the_argument():
    with pytest.raises(ValueError, match="omega"):
        rotor_wrench([H, H, H])
    with pytest.raises(ValueError, match="omega"):
        rotor_wrench([H, H, -1.0, H])
    with pytest.raises(ValueError, match="omega"):
        rotor_wrench([H, np.nan, H, H])
    with pytest.raises(ValueError, match="wrench"):
        mix([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="wrench"):
        mix([np.inf, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="params"):
        mix(np.zeros((3, 4)), np.tile(P.as_array(), (2, 1)))


def omega_strategy(p: QuadParams, margin: float = 0.0):
    element = st.floats(p.omega_min + margin, p.omega_max - margin)
    return arrays(np.float64, (4,), elements=element)


@pytest.mark.parametrize("p", PARAMS, ids=["table1", "idle_floor"])
@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_round_trip_mix_of_rotor_wrench(p, data):
    w = data.draw(omega_strategy(p))
    out = mix(rotor_wrench(w, p), p)
    # Exact up to rounding: the squared speeds to 1e-12 of the range, the speeds to 1e-9 relative
    # (near 0 rad/s the square root amplifies the rounding of w^2, hence the absolute floor).
    np.testing.assert_allclose(out**2, w**2, rtol=0, atol=1e-12 * p.omega_max**2)
    np.testing.assert_allclose(out, w, rtol=1e-9, atol=1e-4)


@pytest.mark.parametrize("p", PARAMS, ids=["table1", "idle_floor"])
@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_feasible_wrench_is_not_saturated(p, data):
    w = data.draw(omega_strategy(p, margin=1.0))
    out, saturated = mix(rotor_wrench(w, p), p, return_saturated=True)
    assert not saturated
    np.testing.assert_allclose(out, w, rtol=1e-9)


@pytest.mark.parametrize("p", PARAMS, ids=["table1", "idle_floor"])
@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_mixer_inverse_inverts_rotor_wrench(p, data):
    w = data.draw(omega_strategy(p))
    np.testing.assert_allclose(
        mixer_inverse(rotor_wrench(w, p), p), w**2, rtol=1e-12, atol=1e-12 * p.omega_max**2
    )
    wrench = rotor_wrench(w, p)
    np.testing.assert_allclose(
        rotor_wrench(np.sqrt(np.maximum(mixer_inverse(wrench, p), 0.0)), p),
        wrench,
        rtol=1e-9,
        atol=1e-12 * p.max_thrust,
    )


absurd = st.floats(allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("p", PARAMS, ids=["table1", "idle_floor"])
@settings(max_examples=500, deadline=None)
@given(wrench=arrays(np.float64, (4,), elements=absurd))
def test_any_wrench_gives_speeds_inside_the_limits(p, wrench):
    with np.errstate(over="ignore"):  # absurd wrenches overflow when the kernels run interpreted
        out = mix(wrench, p)
    assert np.all(np.isfinite(out))
    assert np.all(out >= p.omega_min) and np.all(out <= p.omega_max)


def test_any_wrench_batch_including_extremes():
    big = np.finfo(np.float64).max
    rng = np.random.default_rng(3)
    wrench = rng.choice([0.0, 1.0, -1.0, 1e3, -1e3, 1e305, -1e305, big, -big], size=(500, 4))
    with np.errstate(over="ignore"):
        out = mix(wrench * rng.uniform(0.1, 1.0, size=(500, 4)))
    assert np.all(np.isfinite(out)) and np.all((out >= 0.0) & (out <= P.omega_max))


def test_saturation_policy_is_named():
    assert SATURATION_POLICY == "attitude_first"


@pytest.mark.parametrize("scale", [1.5, 3.0, 1e4])
def test_infeasible_roll_pitch_keeps_their_ratio(scale):
    # A pure roll+pitch command beyond what opposite rotors can give.
    wanted = np.array([P.hover_thrust, 0.6 * scale * P.max_roll_torque, -scale * P.max_roll_torque, 0])
    out, saturated = mix(wanted, return_saturated=True)
    got = rotor_wrench(out)
    assert saturated
    assert got[1] / got[2] == pytest.approx(wanted[1] / wanted[2], rel=1e-9)
    assert np.sign(got[1]) == 1 and np.sign(got[2]) == -1
    # The larger one takes the whole speed range: rotor 1 at omega_max, rotor 3 at omega_min.
    assert abs(got[2]) == pytest.approx(P.max_pitch_torque, rel=1e-9)
    assert out[0] == pytest.approx(P.omega_max) and out[2] == pytest.approx(P.omega_min, abs=1e-5)
    assert got[3] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("thrust", [3.0 * 9.230848, 100.0, 1e9])
def test_feasible_torques_kept_exactly_when_thrust_is_too_high(thrust):
    torques = np.array([0.05, -0.03, 0.004])
    out, saturated = mix(np.array([thrust, *torques]), return_saturated=True)
    got = rotor_wrench(out)
    assert saturated
    np.testing.assert_allclose(got[1:], torques, rtol=1e-12)
    assert got[0] < P.max_thrust and out.max() == pytest.approx(P.omega_max)


def test_highest_thrust_with_a_roll_torque_by_hand():
    # Pure roll torque tau: rotor 4 at omega_max, squared speeds c + r, c - r with r = tau / 2kl, so
    # the largest thrust is 4 k (omega_max^2 - r) = max_thrust - 2 tau / l.
    tau = 0.1
    got = rotor_wrench(mix([50.0, tau, 0.0, 0.0]))
    assert got[0] == pytest.approx(9.230848 - 2 * tau / L, rel=1e-12)
    assert got[1] == pytest.approx(tau, rel=1e-12)


@pytest.mark.parametrize("thrust", [0.0, -5.0, -1e9])
def test_feasible_torques_kept_exactly_when_thrust_is_too_low(thrust):
    torques = np.array([-0.02, 0.01, -0.002])
    out, saturated = mix(np.array([thrust, *torques]), return_saturated=True)
    got = rotor_wrench(out)
    assert saturated
    np.testing.assert_allclose(got[1:], torques, rtol=1e-12)
    assert got[0] > 0.0 and out.min() == pytest.approx(0.0, abs=1e-5)


def test_yaw_given_up_before_roll_and_pitch():
    wanted = np.array([P.hover_thrust, 0.3, -0.2, 5.0])  # roll and pitch feasible, yaw not
    out, saturated = mix(wanted, return_saturated=True)
    got = rotor_wrench(out)
    assert saturated
    np.testing.assert_allclose(got[1:3], wanted[1:3], rtol=1e-12)
    assert 0.0 < got[3] < P.max_yaw_torque
    # What is left for yaw (module docstring): |y| <= (span - |a| - |r|) / 2 with a, r = tau / 2kl,
    # y = tau_psi / 4b, span = omega_max^2 - omega_min^2.
    span = 880.0**2
    a, r = 0.2 / (2 * K * L), 0.3 / (2 * K * L)
    assert got[3] == pytest.approx(4 * B * 0.5 * (span - a - r), rel=1e-9)


def test_pure_yaw_saturates_at_the_yaw_limit_by_hand():
    # Only yaw: the 2-4 pair at omega_max, the 1-3 pair at omega_min; thrust then is half of the
    # maximum, whatever was asked.
    for thrust in (P.hover_thrust, 0.0, 20.0):
        out = mix([thrust, 0.0, 0.0, 1e3])
        np.testing.assert_allclose(out, [0.0, 880.0, 0.0, 880.0], atol=1e-6)
        got = rotor_wrench(out)
        assert got[3] == pytest.approx(2 * B * 880.0**2, rel=1e-12)
        assert got[0] == pytest.approx(9.230848 / 2, rel=1e-12)
