"""The quadcopter's equations of motion in Newton-Euler form, and the integrators.

State layout, frames and rotor conventions: :mod:`quadenv.conventions`. For one env with state
``s = [xi, eta, xi_dot, nu]`` and rotor speeds ``w`` the derivative is

* ``d xi / dt = xi_dot``;
* ``d eta / dt = W_eta^-1 nu`` (Eq. 4);
* ``d xi_dot / dt = -g e_z + (T / m) R e_z - diag(A) xi_dot / m + F_ext / m`` (Eq. 10 with the
  drag of Eq. 21; ``F_ext`` an external force in the inertial frame, e.g. wind);
* ``d nu / dt = I^-1 (-nu x I nu - Gamma + tau_B + tau_ext)`` (Eq. 11), with the rotor gyroscopic
  torque ``Gamma = I_M (nu x e_z) omega_Gamma``, ``omega_Gamma = w1 - w2 + w3 - w4``, and
  ``tau_ext`` an external torque in the body frame.

T and tau_B come from :func:`quadenv.rotors.wrench_from_omega` (Eqs. 7-8 with the yaw sign of
erratum E2). The Euler-Lagrange form of :mod:`quadenv.lagrange` is an independent derivation of
the same angular motion and the tests hold the two together.

Everything here is written once, for one env, on tuples of floats (which the compiler keeps in
registers: no array views, no allocation), and compiled by numba; the public functions loop it over
a leading batch axis. Rotor commands are held constant over a step (zero-order hold), as a
controller running at the step rate would hold them.
"""

from __future__ import annotations

import math

import numpy as np

from quadenv._jit import njit
from quadenv.config import check_count, check_number
from quadenv.params import AX, AY, AZ, I_M, IXX, IYY, IZZ, MOTOR_TAU, G, M, QuadParams
from quadenv.rotors import (
    as_batch,
    as_model,
    check_omega,
    load_params,
    rotor_inertia_yaw_torque,
    rotor_lag,
    wrench_from_omega,
)

INTEGRATORS = ("rk4", "euler")
RK4, EULER = 0, 1


@njit(inline="always")
def sincos_angles(s):
    """(sin phi, cos phi, sin theta, cos theta, sin psi, cos psi) of a state."""
    return (
        math.sin(s[3]), math.cos(s[3]), math.sin(s[4]), math.cos(s[4]),
        math.sin(s[5]), math.cos(s[5]),
    )  # fmt: skip


@njit(inline="always")
def derivative(s, w, w_dot, prm, force, torque, drag, gyroscopic):
    """Newton-Euler derivative of one env's state: a 12-tuple, for the state s (12-tuple).

    w, w_dot: rotor speeds [rad/s] and accelerations [rad/s^2] (4-tuples; the accelerations give
    the ``I_M w_dot`` reaction torque of Eq. 6, zero unless a motor lag is on). prm: the
    parameters as a tuple (:func:`quadenv.rotors.load_params`). force (3-tuple) [N, inertial]
    and torque (3-tuple) [N m, body] are external inputs; ``drag`` and ``gyroscopic`` switch
    Eq. 21's drag and Eq. 11's rotor term.
    """
    return derivative_sc(s, sincos_angles(s), w, w_dot, prm, force, torque, drag, gyroscopic)


@njit(inline="always")
def derivative_sc(s, sc, w, w_dot, prm, force, torque, drag, gyroscopic):
    """:func:`derivative` given the sines and cosines of the state's Euler angles (``sc``, as from
    :func:`sincos_angles`)."""
    m = prm[M]
    thrust, tau_phi, tau_theta, tau_psi = wrench_from_omega(w, prm)
    tau_psi += rotor_inertia_yaw_torque(w_dot, prm)
    s_phi, c_phi, s_the, c_the, s_psi, c_psi = sc
    vx, vy, vz = s[6], s[7], s[8]
    p, q, r = s[9], s[10], s[11]
    # Eq. 4: eta_dot = W_eta^-1 nu
    t_the = s_the / c_the
    yaw_part = s_phi * q + c_phi * r
    phi_dot = p + yaw_part * t_the
    theta_dot = c_phi * q - s_phi * r
    psi_dot = yaw_part / c_the
    # Eq. 10 with Eq. 21: thrust along the third column of R (Eq. 3), gravity, drag
    thrust_m = thrust / m
    ax = thrust_m * (c_psi * s_the * c_phi + s_psi * s_phi) + force[0] / m
    ay = thrust_m * (s_psi * s_the * c_phi - c_psi * s_phi) + force[1] / m
    az = thrust_m * (c_the * c_phi) - prm[G] + force[2] / m
    if drag:
        ax -= prm[AX] * vx / m
        ay -= prm[AY] * vy / m
        az -= prm[AZ] * vz / m
    # Eq. 11: Euler's equations with the rotor gyroscopic torque
    ixx, iyy, izz = prm[IXX], prm[IYY], prm[IZZ]
    gx = 0.0
    gy = 0.0
    if gyroscopic:
        w_gamma = w[0] - w[1] + w[2] - w[3]
        gx = prm[I_M] * q * w_gamma  # Gamma = I_M (nu x e_z) omega_Gamma = I_M (q, -p, 0) omega_Gamma
        gy = -prm[I_M] * p * w_gamma
    p_dot = ((iyy - izz) * q * r - gx + tau_phi + torque[0]) / ixx
    q_dot = ((izz - ixx) * p * r - gy + tau_theta + torque[1]) / iyy
    r_dot = ((ixx - iyy) * p * q + tau_psi + torque[2]) / izz
    return (vx, vy, vz, phi_dot, theta_dot, psi_dot, ax, ay, az, p_dot, q_dot, r_dot)


@njit(inline="always")
def _axpy(x, h, k):
    """x + h k for 12-tuples."""
    return (
        x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3],
        x[4] + h * k[4], x[5] + h * k[5], x[6] + h * k[6], x[7] + h * k[7],
        x[8] + h * k[8], x[9] + h * k[9], x[10] + h * k[10], x[11] + h * k[11],
    )  # fmt: skip


@njit(inline="always")
def _rk4_sum(x, h, k1, k2, k3, k4):
    """x + h/6 (k1 + 2 k2 + 2 k3 + k4) for 12-tuples."""
    c = h / 6.0
    return (
        x[0] + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        x[4] + c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        x[5] + c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        x[6] + c * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        x[7] + c * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
        x[8] + c * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
        x[9] + c * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
        x[10] + c * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
        x[11] + c * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]),
    )


@njit
def integrate(s, w0, w_cmd, prm, force, torque, drag, gyroscopic, h, substeps, method):
    """One env's state s (12-tuple) after ``substeps`` steps of length h; returns (state, rotors).

    The rotors start at w0 and follow the held command w_cmd through the exact first-order lag
    (:func:`quadenv.rotors.rotor_lag`; at once with motor_tau = 0), evaluated at each stage's own
    time, so the scheme keeps its order with the lag on. method: ``RK4`` (classical fourth order)
    or ``EULER`` (explicit, the paper's).
    """
    w = w0
    for _ in range(substeps):
        wa, da = rotor_lag(w, w_cmd, prm, 0.0)
        k1 = derivative(s, wa, da, prm, force, torque, drag, gyroscopic)
        if method == EULER:
            s = _axpy(s, h, k1)
            w, _ = rotor_lag(w, w_cmd, prm, h)
            continue
        wb, db = rotor_lag(w, w_cmd, prm, 0.5 * h)
        k2 = derivative(_axpy(s, 0.5 * h, k1), wb, db, prm, force, torque, drag, gyroscopic)
        k3 = derivative(_axpy(s, 0.5 * h, k2), wb, db, prm, force, torque, drag, gyroscopic)
        wc, dc = rotor_lag(w, w_cmd, prm, h)
        k4 = derivative(_axpy(s, h, k3), wc, dc, prm, force, torque, drag, gyroscopic)
        s = _rk4_sum(s, h, k1, k2, k3, k4)
        w = wc
    return s, w


@njit(inline="always")
def load_state(A, i):
    """Row i of an (N, >=12) array as a 12-tuple."""
    return (
        A[i, 0], A[i, 1], A[i, 2], A[i, 3], A[i, 4], A[i, 5],
        A[i, 6], A[i, 7], A[i, 8], A[i, 9], A[i, 10], A[i, 11],
    )  # fmt: skip


@njit(inline="always")
def store_state(A, i, s):
    for j in range(12):
        A[i, j] = s[j]


def _derivative_batch_py(state, omega, model, force, torque, drag, gyroscopic, out):
    for i in range(state.shape[0]):
        fi = i if force.shape[0] > 1 else 0
        ti = i if torque.shape[0] > 1 else 0
        ds = derivative(
            load_state(state, i),
            (omega[i, 0], omega[i, 1], omega[i, 2], omega[i, 3]),
            (0.0, 0.0, 0.0, 0.0),
            load_params(model, i if model.shape[0] > 1 else 0),
            (force[fi, 0], force[fi, 1], force[fi, 2]),
            (torque[ti, 0], torque[ti, 1], torque[ti, 2]),
            drag,
            gyroscopic,
        )
        store_state(out, i, ds)


def _integrate_batch_py(state, omega, model, force, torque, drag, gyroscopic, h, substeps, method):
    for i in range(state.shape[0]):
        fi = i if force.shape[0] > 1 else 0
        ti = i if torque.shape[0] > 1 else 0
        w = (omega[i, 0], omega[i, 1], omega[i, 2], omega[i, 3])
        s, _ = integrate(
            load_state(state, i),
            w,
            w,
            load_params(model, i if model.shape[0] > 1 else 0),
            (force[fi, 0], force[fi, 1], force[fi, 2]),
            (torque[ti, 0], torque[ti, 1], torque[ti, 2]),
            drag,
            gyroscopic,
            h,
            substeps,
            method,
        )
        store_state(state, i, s)


derivative_batch = njit(_derivative_batch_py)
integrate_batch = njit(nogil=True)(_integrate_batch_py)


def integrate_batch_parallel(state, omega, model, force, torque, drag, gyroscopic, h, substeps, method,
                             runner=None):  # fmt: skip
    """:func:`integrate_batch` with the batch split over the cores (quadenv._threads)."""
    from quadenv._threads import BlockRunner

    runner = runner or BlockRunner(state.shape[0])

    def args(rows):
        m = model[rows] if model.shape[0] > 1 else model
        f = force[rows] if force.shape[0] > 1 else force
        t = torque[rows] if torque.shape[0] > 1 else torque
        return (state[rows], omega[rows], m, f, t, drag, gyroscopic, h, substeps, method)

    runner.run(integrate_batch, args)


# Public, batched API ----------------------------------------------------------------------------
_ZERO3 = np.zeros((1, 3))


def _external(name, value, batch):
    if value is None:
        return _ZERO3
    array, _ = as_batch(name, value, 3)
    if array.shape[0] not in (1, batch):
        raise ValueError(f"{name} has {array.shape[0]} rows for a batch of {batch}")
    return array


def _inputs(state, omega, params, force, torque):
    state, single = as_batch("state", state, 12)
    omega, _ = as_batch("omega", omega, 4)
    check_omega(omega)
    if omega.shape[0] != state.shape[0]:
        if omega.shape[0] != 1:
            raise ValueError(f"omega has {omega.shape[0]} rows for a state batch of {state.shape[0]}")
        omega = np.repeat(omega, state.shape[0], axis=0)
    n = state.shape[0]
    model = as_model(params, n)
    return state, single, omega, model, _external("force", force, n), _external("torque", torque, n)


def state_derivative(
    state,
    omega,
    params: QuadParams | None = None,
    *,
    force=None,
    torque=None,
    drag: bool = True,
    gyroscopic: bool = True,
) -> np.ndarray:
    """Newton-Euler state derivative (Eqs. 4, 7-8, 10-11, 21).

    Args:
        state: shape (12,) or (N, 12), layout of :mod:`quadenv.conventions`.
        omega: rotor speeds [rad/s], shape (4,) or (N, 4), non-negative.
        params: a :class:`QuadParams` (default Table 1) or packed rows (N, MODEL_SIZE).
        force: external force [N] in the inertial frame, (3,) or (N, 3).
        torque: external torque [N m] in the body frame, (3,) or (N, 3).
        drag: include the linear drag of Eq. 21.
        gyroscopic: include the rotor gyroscopic torque of Eq. 11.

    Returns:
        d state / dt, the shape of ``state``.
    """
    state, single, omega, model, force, torque = _inputs(state, omega, params, force, torque)
    out = np.empty_like(state)
    derivative_batch(state, omega, model, force, torque, drag, gyroscopic, out)
    return out[0] if single else out


def step(
    state,
    omega,
    dt: float,
    params: QuadParams | None = None,
    *,
    method: str = "rk4",
    substeps: int = 1,
    force=None,
    torque=None,
    drag: bool = True,
    gyroscopic: bool = True,
) -> np.ndarray:
    """The state after ``dt`` seconds with rotor speeds ``omega`` held: ``substeps`` fixed steps.

    method: ``"rk4"`` (default; see docs/integration.md for the step study) or ``"euler"``
    (explicit Euler, the paper's integrator, for reproducing its figures). Other arguments as in
    :func:`state_derivative`. Returns a new array; the input is not changed.
    """
    if method not in INTEGRATORS:
        raise ValueError(f"method must be one of {INTEGRATORS}, got {method!r}")
    dt = check_number("dt", dt, low=0.0, low_open=True)
    substeps = check_count("substeps", substeps)
    state, single, omega, model, force, torque = _inputs(state, omega, params, force, torque)
    if np.any(model[:, MOTOR_TAU] > 0.0):
        raise ValueError(
            "params.motor_tau > 0: step() holds the rotor speeds; the motor lag needs the rotor"
            " state that the environments carry (quadenv.disturbances.Disturbances.motor_tau)"
        )
    out = state.copy()
    integrate_batch(
        out,
        omega,
        model,
        force,
        torque,
        drag,
        gyroscopic,
        float(dt) / substeps,
        int(substeps),
        INTEGRATORS.index(method),
    )
    return out[0] if single else out


def rotation_matrix(eta) -> np.ndarray:
    """R_IB of Eq. 3 (body to inertial, Z-Y-X Euler angles), shape (3, 3) or (N, 3, 3)."""
    eta = np.asarray(eta, dtype=np.float64)
    phi, theta, psi = eta[..., 0], eta[..., 1], eta[..., 2]
    sf, cf, st, ct, ss, cs = (
        np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi)
    )  # fmt: skip
    rows = [
        [cs * ct, cs * st * sf - ss * cf, cs * st * cf + ss * sf],
        [ss * ct, ss * st * sf + cs * cf, ss * st * cf - cs * sf],
        [-st, ct * sf, ct * cf],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def hover_state(position=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """A state at rest, level, at ``position`` with heading ``yaw``: shape (12,)."""
    s = np.zeros(12)
    s[0:3] = position
    s[5] = yaw
    return s
