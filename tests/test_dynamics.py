"""Newton-Euler dynamics: independent test vectors, equilibria, analytic solutions, conservation
laws, external inputs, the gyroscopic term, batching and input errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from quadenv.sim.dynamics import hover_state, rotation_matrix, state_derivative, step
from quadenv.sim.params import MODEL_SIZE, QuadParams
from quadenv.sim.rotors import rotor_wrench

P = QuadParams()
H = P.hover_omega
HOVER = np.full(4, H)
OFF = np.zeros(4)
VECTORS = Path(__file__).parent / "data" / "dynamics-test-vectors.json"


# Test vectors of an independent implementation ---------------------------------------------------
def load_vectors():
    data = json.loads(VECTORS.read_text())
    return data["params"], data["vectors"]


def test_vector_parameters_are_table_1():
    params, vectors = load_vectors()
    assert len(vectors) == 20
    renamed = {("I_M" if key == "IM" else key): value for key, value in params.items()}
    assert QuadParams(**renamed) == P


@pytest.mark.parametrize("index", range(20))
def test_vector(index):
    _, vectors = load_vectors()
    v = vectors[index]
    derivative = np.array(v["derivative"])
    np.testing.assert_allclose(state_derivative(v["state"], v["omega"]), derivative, rtol=1e-12)
    wrench = rotor_wrench(v["omega"])
    np.testing.assert_allclose(wrench[0], v["thrust"], rtol=1e-12)
    np.testing.assert_allclose(wrench[1:], v["torque"], rtol=1e-12)


def test_vectors_batched():
    _, vectors = load_vectors()
    states = np.array([v["state"] for v in vectors])
    omegas = np.array([v["omega"] for v in vectors])
    expected = np.array([v["derivative"] for v in vectors])
    np.testing.assert_allclose(state_derivative(states, omegas), expected, rtol=1e-12)


# Equilibrium ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_hover_holds_position_and_attitude(method):
    start = hover_state(position=(1.0, -2.0, 3.0), yaw=0.7)
    s = start.copy()
    for _ in range(10):  # 10 s in 1 s calls of 100 steps of 10 ms
        s = step(s, HOVER, 1.0, method=method, substeps=100)
        np.testing.assert_allclose(s[:6], start[:6], rtol=0, atol=1e-9)
        np.testing.assert_allclose(s[6:], 0.0, rtol=0, atol=1e-9)


def test_hover_derivative_is_zero():
    np.testing.assert_allclose(state_derivative(hover_state(yaw=2.0), HOVER), 0.0, atol=1e-14)


# Analytic solutions -------------------------------------------------------------------------------
def test_free_fall_without_drag():
    s = hover_state(position=(0.0, 0.0, 10.0))
    t = 1.5
    rk4 = step(s, OFF, t, substeps=150, drag=False)
    assert rk4[2] == pytest.approx(10.0 - 9.81 * t**2 / 2, rel=1e-13)
    assert rk4[8] == pytest.approx(-9.81 * t, rel=1e-13)
    np.testing.assert_array_equal(rk4[[0, 1, 3, 4, 5, 6, 7, 9, 10, 11]], 0.0)
    # Explicit Euler lags by one step in position: z_n = z0 - g dt^2 n (n - 1) / 2.
    dt, n = 0.01, 150
    euler = step(s, OFF, t, method="euler", substeps=n, drag=False)
    assert euler[2] == pytest.approx(10.0 - 9.81 * dt**2 * n * (n - 1) / 2, rel=1e-12)
    assert euler[8] == pytest.approx(-9.81 * t, rel=1e-12)


def test_free_fall_with_drag():
    # m v' = -m g - Az v: v(t) = -vt + (v0 + vt) e^(-t/tau), tau = m / Az, vt = m g / Az;
    # horizontally m v' = -A v: v(t) = v0 e^(-t/tau).
    m, A, g = 0.468, 0.25, 9.81
    tau, vt = m / A, m * g / A
    assert vt == pytest.approx(18.36432)
    v0 = np.array([1.5, -2.0, 3.0])
    s = hover_state()
    s[6:9] = v0
    for t in (0.5, 2.0, 6.0):
        end = step(s, OFF, t, substeps=round(t / 0.01))
        decay = math.exp(-t / tau)
        vz = -vt + (v0[2] + vt) * decay
        z = -vt * t + (v0[2] + vt) * tau * (1 - decay)
        assert end[8] == pytest.approx(vz, rel=1e-9)
        assert end[2] == pytest.approx(z, rel=1e-9)
        np.testing.assert_allclose(end[6:8], v0[:2] * decay, rtol=1e-9)
        np.testing.assert_allclose(end[0:2], v0[:2] * tau * (1 - decay), rtol=1e-9)


def test_terminal_speed_from_rest():
    s = step(hover_state(), OFF, 40.0, substeps=4000)
    assert s[8] == pytest.approx(-0.468 * 9.81 / 0.25, rel=1e-8)  # vz(t) = -vt (1 - e^(-Az t / m))


def test_drag_decay_at_hover_thrust():
    # Level at hover thrust, moving horizontally: only drag acts, x(t) = v0 tau (1 - e^(-t/tau)).
    s = hover_state()
    s[6:8] = [2.0, -1.0]
    end = step(s, HOVER, 3.0, substeps=300)
    tau = 0.468 / 0.25
    np.testing.assert_allclose(
        end[0:2], np.array([2.0, -1.0]) * tau * (1 - math.exp(-3 / tau)), rtol=1e-9
    )
    assert abs(end[2]) < 1e-12


# Torque-free rotation -----------------------------------------------------------------------------
@pytest.mark.parametrize("params", [P, P.replace(Iyy=6.0e-3)], ids=["symmetric", "asymmetric"])
def test_torque_free_tumbling_conserves_momentum_and_energy(params):
    # Rotors balanced at hover (zero torque, omega_Gamma = 0), drag and gyroscopic term off:
    # a free rigid body, spinning mostly about body z with a wobble.
    I = params.inertia
    s = hover_state()
    s[9:12] = [2.0, -1.5, 8.0]
    w = np.full(4, params.hover_omega)

    def momentum_and_energy(state):
        nu = state[9:12]
        return rotation_matrix(state[3:6]) @ (I * nu), 0.5 * nu @ (I * nu)

    L0, E0 = momentum_and_energy(s)
    worst_L = worst_E = largest_theta = body_change = 0.0
    for _ in range(100):  # 10 s
        s = step(s, w, 0.1, params, substeps=100, drag=False, gyroscopic=False)
        L, E = momentum_and_energy(s)
        worst_L = max(worst_L, np.linalg.norm(L - L0) / np.linalg.norm(L0))
        worst_E = max(worst_E, abs(E - E0) / E0)
        largest_theta = max(largest_theta, abs(s[4]))
        body_change = max(body_change, np.linalg.norm(I * s[9:12] - I * np.array([2.0, -1.5, 8.0])))
    assert worst_L < 1e-8
    assert worst_E < 1e-8
    assert largest_theta < math.radians(30)  # far from the Euler-angle singularity
    # Not a trivial motion: the body-frame momentum does change, by a large fraction.
    assert body_change > 0.1 * np.linalg.norm(L0)


# External inputs ----------------------------------------------------------------------------------
def test_external_force_accelerates_by_force_over_mass():
    F = np.array([0.3, -0.2, 0.5])
    d = state_derivative(hover_state(yaw=0.4), HOVER, force=F)
    np.testing.assert_allclose(d[6:9], F / 0.468, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(d[9:12], 0.0, atol=1e-15)
    # Over 1 s without drag: xi = F t^2 / 2m, attitude unchanged.
    end = step(hover_state(), HOVER, 1.0, substeps=100, force=F, drag=False)
    np.testing.assert_allclose(end[0:3], F / (2 * 0.468), rtol=1e-12)
    np.testing.assert_allclose(end[3:6], 0.0, atol=1e-15)


def test_external_torque_accelerates_by_torque_over_inertia():
    tau = np.array([1e-3, -2e-3, 5e-4])
    d = state_derivative(hover_state(), HOVER, torque=tau)
    np.testing.assert_allclose(d[9:12], tau / np.array([4.856e-3, 4.856e-3, 8.801e-3]), rtol=1e-12)
    np.testing.assert_allclose(d[6:9], 0.0, atol=1e-14)


def test_thrust_acts_along_body_z():
    # Tilted, at rest, rotors at hover: acceleration = (T / m) R e_z - g e_z, with R from Eq. 3.
    s = hover_state()
    s[3:6] = [0.3, -0.2, 1.1]
    d = state_derivative(s, HOVER)
    R = rotation_matrix(s[3:6])
    np.testing.assert_allclose(d[6:9], 9.81 * R[:, 2] - [0, 0, 9.81], rtol=1e-12, atol=1e-15)


def test_rotation_matrix_is_z_y_x():
    phi, theta, psi = 0.3, -0.4, 1.2
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    R = rotation_matrix([phi, theta, psi])
    np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert rotation_matrix(np.zeros((7, 3))).shape == (7, 3, 3)


# Gyroscopic term ----------------------------------------------------------------------------------
def test_gyroscopic_term_by_hand():
    s = hover_state()
    s[3:6] = [0.1, 0.2, 0.3]
    s[9:12] = [1.2, -0.7, 0.4]
    w = np.array([700.0, 600.0, 650.0, 580.0])
    w_gamma = 700.0 - 600.0 + 650.0 - 580.0  # 170 rad/s
    on = state_derivative(s, w)
    off = state_derivative(s, w, gyroscopic=False)
    # Gamma = I_M (nu x e_z) w_Gamma = I_M (q, -p, 0) w_Gamma, subtracted in Eq. 11.
    expected = np.zeros(12)
    expected[9] = -3.357e-5 * (-0.7) * w_gamma / 4.856e-3
    expected[10] = 3.357e-5 * 1.2 * w_gamma / 4.856e-3
    np.testing.assert_allclose(on - off, expected, rtol=1e-9, atol=1e-15)
    assert expected[9] == pytest.approx(0.8226, abs=1e-4)


def test_gyroscopic_term_vanishes_for_balanced_spin_pairs():
    s = hover_state()
    s[9:12] = [1.0, 2.0, 3.0]
    w = np.array([600.0, 640.0, 680.0, 640.0])  # w1 + w3 = w2 + w4
    np.testing.assert_array_equal(state_derivative(s, w), state_derivative(s, w, gyroscopic=False))


# Batching -----------------------------------------------------------------------------------------
def randomised_batch(n=16, seed=0):
    rng = np.random.default_rng(seed)
    inertia = P.Ixx * rng.uniform(0.8, 1.2, (n, 2))
    params = [
        P.replace(
            m=P.m * rng.uniform(0.8, 1.2),
            Ixx=inertia[i, 0],
            Iyy=inertia[i, 1],
            Izz=inertia[i].sum() * rng.uniform(0.8, 0.95),  # a rigid body: Izz <= Ixx + Iyy
            k=P.k * rng.uniform(0.8, 1.2),
            b=P.b * rng.uniform(0.8, 1.2),
            Ax=rng.uniform(0.0, 0.5),
        )
        for i in range(n)
    ]
    states = np.concatenate(
        [
            rng.uniform(-2, 2, (n, 3)),
            rng.uniform(-1.2, 1.2, (n, 3)),
            rng.uniform(-2, 2, (n, 3)),
            rng.uniform(-3, 3, (n, 3)),
        ],
        axis=1,
    )
    omegas = rng.uniform(400, 880, (n, 4))
    force = rng.normal(0, 0.5, (n, 3))
    torque = rng.normal(0, 1e-3, (n, 3))
    return params, states, omegas, force, torque


def test_batch_equals_single_calls_state_derivative():
    params, states, omegas, force, torque = randomised_batch()
    rows = np.stack([p.as_array() for p in params])
    batch = state_derivative(states, omegas, rows, force=force, torque=torque)
    single = np.stack(
        [
            state_derivative(states[i], omegas[i], params[i], force=force[i], torque=torque[i])
            for i in range(len(params))
        ]
    )
    assert np.array_equal(batch, single)


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_batch_equals_single_calls_step(method):
    params, states, omegas, force, torque = randomised_batch(seed=1)
    rows = np.stack([p.as_array() for p in params])
    kwargs = {"method": method, "substeps": 3}
    batch = step(states, omegas, 0.01, rows, force=force, torque=torque, **kwargs)
    single = np.stack(
        [
            step(states[i], omegas[i], 0.01, params[i], force=force[i], torque=torque[i], **kwargs)
            for i in range(len(params))
        ]
    )
    assert np.array_equal(batch, single)
    assert not np.array_equal(batch, states)


def test_one_parameter_row_and_one_omega_broadcast():
    _, states, omegas, _, _ = randomised_batch(seed=2)
    one = step(states, omegas[0], 0.01, P.as_array()[None, :])
    assert np.array_equal(one, step(states, np.tile(omegas[0], (len(states), 1)), 0.01, P))


def test_inputs_are_not_modified():
    s = hover_state()
    s[9] = 1.0
    before = s.copy()
    out = step(s, HOVER, 0.01)
    state_derivative(s, HOVER)
    assert np.array_equal(s, before) and out is not s


# Input errors -------------------------------------------------------------------------------------
S0 = hover_state()


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"state": np.zeros(11)}, "state"),
        ({"state": np.zeros((2, 3, 12))}, "state"),
        ({"state": np.full(12, np.nan)}, "state"),
        ({"state": np.r_[np.inf, np.zeros(11)]}, "state"),
        ({"omega": np.zeros(3)}, "omega"),
        ({"omega": np.zeros((2, 5))}, "omega"),
        ({"omega": [H, H, np.nan, H]}, "omega"),
        ({"omega": [H, np.inf, H, H]}, "omega"),
        ({"omega": [H, H, H, -1.0]}, "omega"),
        ({"state": np.zeros((2, 12)), "omega": np.zeros((3, 4))}, "omega"),
        ({"state": np.zeros((2, 12)), "params": np.zeros((3, MODEL_SIZE)) + 1}, "params"),
        ({"params": np.ones(MODEL_SIZE + 1)}, "params"),
        ({"params": "table1"}, "params"),
        ({"state": "level"}, "state"),
        ({"omega": [H, H, None, H]}, "omega"),
        ({"force": np.zeros(2)}, "force"),
        ({"force": [0.0, np.nan, 0.0]}, "force"),
        ({"state": np.zeros((2, 12)), "force": np.zeros((3, 3))}, "force"),
        ({"torque": np.zeros(4)}, "torque"),
        ({"torque": [np.inf, 0.0, 0.0]}, "torque"),
    ],
)
@pytest.mark.parametrize("function", ["state_derivative", "step"])
def test_input_errors_name_the_argument(function, kwargs, name):
    args = {"state": S0, "omega": HOVER, **kwargs}
    extra = {k: v for k, v in args.items() if k in ("force", "torque")}
    with pytest.raises(ValueError, match=name):
        if function == "step":
            step(args["state"], args["omega"], 0.01, args.get("params"), **extra)
        else:
            state_derivative(args["state"], args["omega"], args.get("params"), **extra)


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf, "0.01", None])
def test_bad_dt(dt):
    with pytest.raises(ValueError, match="dt"):
        step(S0, HOVER, dt)


@pytest.mark.parametrize("substeps", [0, -1, 1.5, True, "2"])
def test_bad_substeps(substeps):
    with pytest.raises(ValueError, match="substeps"):
        step(S0, HOVER, 0.01, substeps=substeps)


@pytest.mark.parametrize("method", ["rk45", "RK4", "", None])
def test_bad_method(method):
    with pytest.raises(ValueError, match="method"):
        step(S0, HOVER, 0.01, method=method)
