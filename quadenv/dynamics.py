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

Everything here is written once, for one env, and compiled by numba; the public functions loop it
over a leading batch axis. Rotor speeds are held constant over a step (zero-order hold), as a
controller running at the step rate would hold them.
"""

from __future__ import annotations

import math

import numpy as np

from quadenv._jit import njit, prange
from quadenv.params import AX, AY, AZ, I_M, IXX, IYY, IZZ, G, M, QuadParams
from quadenv.rotors import as_batch, as_model, check_omega, wrench_from_omega

INTEGRATORS = ("rk4", "euler")
RK4, EULER = 0, 1


@njit
def derivative_into(s, w, P, force, torque, drag, gyroscopic, out):
    """Newton-Euler derivative of one env's state s (12,) at rotor speeds w (4,), into out (12,).

    force (3,) [N, inertial] and torque (3,) [N m, body] are external inputs; ``drag`` and
    ``gyroscopic`` switch Eq. 21's drag and Eq. 11's rotor term.
    """
    m = P[M]
    thrust, tau_phi, tau_theta, tau_psi = wrench_from_omega(w, P)
    s_phi, c_phi = math.sin(s[3]), math.cos(s[3])
    s_the, c_the = math.sin(s[4]), math.cos(s[4])
    s_psi, c_psi = math.sin(s[5]), math.cos(s[5])
    vx, vy, vz = s[6], s[7], s[8]
    p, q, r = s[9], s[10], s[11]

    out[0] = vx
    out[1] = vy
    out[2] = vz
    # Eq. 4: eta_dot = W_eta^-1 nu
    t_the = s_the / c_the
    out[3] = p + (s_phi * q + c_phi * r) * t_the
    out[4] = c_phi * q - s_phi * r
    out[5] = (s_phi * q + c_phi * r) / c_the
    # Eq. 10 with Eq. 21: thrust along the third column of R (Eq. 3), gravity, drag
    thrust_m = thrust / m
    ax = thrust_m * (c_psi * s_the * c_phi + s_psi * s_phi) + force[0] / m
    ay = thrust_m * (s_psi * s_the * c_phi - c_psi * s_phi) + force[1] / m
    az = thrust_m * (c_the * c_phi) - P[G] + force[2] / m
    if drag:
        ax -= P[AX] * vx / m
        ay -= P[AY] * vy / m
        az -= P[AZ] * vz / m
    out[6] = ax
    out[7] = ay
    out[8] = az
    # Eq. 11: Euler's equations with the rotor gyroscopic torque
    ixx, iyy, izz = P[IXX], P[IYY], P[IZZ]
    gx = 0.0
    gy = 0.0
    if gyroscopic:
        w_gamma = w[0] - w[1] + w[2] - w[3]
        gx = P[I_M] * q * w_gamma  # Gamma = I_M (nu x e_z) omega_Gamma = I_M (q, -p, 0) omega_Gamma
        gy = -P[I_M] * p * w_gamma
    out[9] = ((iyy - izz) * q * r - gx + tau_phi + torque[0]) / ixx
    out[10] = ((izz - ixx) * p * r - gy + tau_theta + torque[1]) / iyy
    out[11] = ((ixx - iyy) * p * q + tau_psi + torque[2]) / izz


@njit
def integrate_into(s, w, P, force, torque, drag, gyroscopic, h, substeps, method, work):
    """Advance one env's state s (12,) in place by ``substeps`` steps of length h, w held.

    method: ``RK4`` (classical fourth order) or ``EULER`` (explicit, the paper's). work: scratch of
    shape (5, 12).
    """
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    for _ in range(substeps):
        derivative_into(s, w, P, force, torque, drag, gyroscopic, k1)
        if method == EULER:
            for j in range(12):
                s[j] += h * k1[j]
            continue
        for j in range(12):
            tmp[j] = s[j] + 0.5 * h * k1[j]
        derivative_into(tmp, w, P, force, torque, drag, gyroscopic, k2)
        for j in range(12):
            tmp[j] = s[j] + 0.5 * h * k2[j]
        derivative_into(tmp, w, P, force, torque, drag, gyroscopic, k3)
        for j in range(12):
            tmp[j] = s[j] + h * k3[j]
        derivative_into(tmp, w, P, force, torque, drag, gyroscopic, k4)
        for j in range(12):
            s[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


def _derivative_batch_py(state, omega, model, force, torque, drag, gyroscopic, out):
    for i in prange(state.shape[0]):
        derivative_into(
            state[i],
            omega[i],
            model[i if model.shape[0] > 1 else 0],
            force[i if force.shape[0] > 1 else 0],
            torque[i if torque.shape[0] > 1 else 0],
            drag,
            gyroscopic,
            out[i],
        )


def _integrate_batch_py(state, omega, model, force, torque, drag, gyroscopic, h, n, method, work):
    for i in prange(state.shape[0]):
        integrate_into(
            state[i],
            omega[i],
            model[i if model.shape[0] > 1 else 0],
            force[i if force.shape[0] > 1 else 0],
            torque[i if torque.shape[0] > 1 else 0],
            drag,
            gyroscopic,
            h,
            n,
            method,
            work[i],
        )


derivative_batch = njit(_derivative_batch_py)
integrate_batch = njit(_integrate_batch_py)
# The same loops over threads, for large batches (the loop bodies are independent envs).
integrate_batch_parallel = njit(parallel=True)(_integrate_batch_py)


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
    if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number, got {dt!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    state, single, omega, model, force, torque = _inputs(state, omega, params, force, torque)
    out = state.copy()
    work = np.empty((out.shape[0], 5, 12))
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
        work,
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
