"""The Euler-Lagrange form of the angular motion (Eqs. 16-20), kept as an independent cross-check.

Newton-Euler (:mod:`quadenv.sim.dynamics`) integrates body rates nu; the Lagrangian form works with the
Euler-angle rates eta_dot directly. Written from the paper's equations, not from the Newton-Euler
code, so that their agreement (tested on random states) proves both.

Errata handled here (``form="corrected"``, the default; ``form="paper"`` gives the printed
equations, so the tests can show that each fix matters):

* E4, Eq. 12: entries (1, 3) and (3, 2) of d/dt(W_eta^-1) are misprinted.
* E5, Eq. 17: the rotational energy is 1/2 eta_dot^T J eta_dot (not eta_ddot).
* E6, Eq. 19: C_21 has ``psi_dot S_phi^2 C_theta``, not ``psi_dot S_phi C_theta``.
* E7, Eqs. 14, 18, 20: the generalised force of the body torque is W_eta^T tau_B, and the rotor
  gyroscopic torque Gamma enters too: eta_ddot = J^-1 (W_eta^T (tau_B - Gamma) - C eta_dot).

All functions take a leading batch axis: eta, eta_dot (..., 3).
"""

from __future__ import annotations

import numpy as np

from quadenv.sim.params import QuadParams

FORMS = ("corrected", "paper")


def _check_form(form: str) -> None:
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")


def _trig(eta):
    eta = np.asarray(eta, dtype=np.float64)
    phi, theta = eta[..., 0], eta[..., 1]
    return np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)


def _matrix(rows):
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def W_eta(eta) -> np.ndarray:
    """W_eta of Eq. 4: nu = W_eta eta_dot. Shape (..., 3, 3); det = cos(theta) (erratum E1)."""
    sf, cf, st, ct = _trig(eta)
    zero, one = np.zeros_like(sf), np.ones_like(sf)
    return _matrix([[one, zero, -st], [zero, cf, ct * sf], [zero, -sf, ct * cf]])


def W_eta_inv(eta) -> np.ndarray:
    """W_eta^-1 of Eq. 4: eta_dot = W_eta^-1 nu. Shape (..., 3, 3)."""
    sf, cf, st, ct = _trig(eta)
    zero, one = np.zeros_like(sf), np.ones_like(sf)
    tt = st / ct
    return _matrix([[one, sf * tt, cf * tt], [zero, cf, -sf], [zero, sf / ct, cf / ct]])


def W_eta_inv_dot(eta, eta_dot, form: str = "corrected") -> np.ndarray:
    """d/dt (W_eta^-1) of Eq. 12, shape (..., 3, 3); ``form="paper"`` has the misprints of E4."""
    _check_form(form)
    sf, cf, st, ct = _trig(eta)
    eta_dot = np.asarray(eta_dot, dtype=np.float64)
    dphi, dthe = eta_dot[..., 0], eta_dot[..., 1]
    tt = st / ct
    zero = np.zeros_like(sf)
    e12 = dphi * cf * tt + dthe * sf / ct**2
    e13 = -dphi * sf * tt + dthe * cf / ct**2
    e32 = dphi * cf / ct + dthe * sf * tt / ct
    if form == "paper":
        e13 = -dphi * sf * ct + dthe * cf / ct**2
        e32 = dphi * cf / ct + dphi * sf * tt / ct
    return _matrix(
        [
            [zero, e12, e13],
            [zero, -dphi * sf, -dphi * cf],
            [zero, e32, -dphi * sf / ct + dthe * cf * tt / ct],
        ]
    )


def J_matrix(eta, params: QuadParams | None = None) -> np.ndarray:
    """J = W_eta^T I W_eta of Eq. 16, written out as the paper gives it. Shape (..., 3, 3)."""
    p = params or QuadParams()
    ixx, iyy, izz = p.Ixx, p.Iyy, p.Izz
    sf, cf, st, ct = _trig(eta)
    j13 = -ixx * st
    j23 = (iyy - izz) * cf * sf * ct
    return _matrix(
        [
            [np.full_like(sf, ixx), np.zeros_like(sf), j13],
            [np.zeros_like(sf), iyy * cf**2 + izz * sf**2, j23],
            [j13, j23, ixx * st**2 + iyy * sf**2 * ct**2 + izz * cf**2 * ct**2],
        ]
    )


def C_matrix(eta, eta_dot, params: QuadParams | None = None, form: str = "corrected") -> np.ndarray:
    """The Coriolis matrix C(eta, eta_dot) of Eq. 19, shape (..., 3, 3); ``"paper"`` keeps E6."""
    _check_form(form)
    p = params or QuadParams()
    ixx, iyy, izz = p.Ixx, p.Iyy, p.Izz
    sf, cf, st, ct = _trig(eta)
    eta_dot = np.asarray(eta_dot, dtype=np.float64)
    dphi, dthe, dpsi = eta_dot[..., 0], eta_dot[..., 1], eta_dot[..., 2]
    c11 = np.zeros_like(sf)
    c12 = (
        (iyy - izz) * (dthe * cf * sf + dpsi * sf**2 * ct)
        + (izz - iyy) * dpsi * cf**2 * ct
        - ixx * dpsi * ct
    )
    c13 = (izz - iyy) * dpsi * cf * sf * ct**2
    sf_c21 = sf if form == "paper" else sf**2  # erratum E6
    c21 = (
        (izz - iyy) * (dthe * cf * sf + dpsi * sf_c21 * ct)
        + (iyy - izz) * dpsi * cf**2 * ct
        + ixx * dpsi * ct
    )
    c22 = (izz - iyy) * dphi * cf * sf
    c23 = -ixx * dpsi * st * ct + iyy * dpsi * sf**2 * st * ct + izz * dpsi * cf**2 * st * ct
    c31 = (iyy - izz) * dpsi * ct**2 * sf * cf - ixx * dthe * ct
    c32 = (
        (izz - iyy) * (dthe * cf * sf * st + dphi * sf**2 * ct)
        + (iyy - izz) * dphi * cf**2 * ct
        + ixx * dpsi * st * ct
        - iyy * dpsi * sf**2 * st * ct
        - izz * dpsi * cf**2 * st * ct
    )
    c33 = (
        (iyy - izz) * dphi * cf * sf * ct**2
        - iyy * dthe * sf**2 * ct * st
        - izz * dthe * cf**2 * ct * st
        + ixx * dthe * ct * st
    )
    return _matrix([[c11, c12, c13], [c21, c22, c23], [c31, c32, c33]])


def gyroscopic_torque(nu, omega, params: QuadParams | None = None) -> np.ndarray:
    """Gamma = I_M (nu x e_z) omega_Gamma, omega_Gamma = w1 - w2 + w3 - w4 (Eq. 11). Shape (..., 3)."""
    p = params or QuadParams()
    nu = np.asarray(nu, dtype=np.float64)
    omega = np.asarray(omega, dtype=np.float64)
    w_gamma = omega[..., 0] - omega[..., 1] + omega[..., 2] - omega[..., 3]
    e_z = np.broadcast_to([0.0, 0.0, 1.0], nu.shape)
    return p.I_M * np.cross(nu, e_z) * w_gamma[..., None]


def _matvec(A, x):
    return np.einsum("...ij,...j->...i", A, x)


def eta_ddot(
    eta, eta_dot, tau_B, params: QuadParams | None = None, gamma=None, form: str = "corrected"
) -> np.ndarray:
    """Euler-angle accelerations from Eq. 20, shape (..., 3).

    corrected (E6, E7): ``J^-1 (W_eta^T (tau_B - Gamma) - C eta_dot)``; paper: ``J^-1 (tau_B - C
    eta_dot)`` with the printed C. ``gamma`` is the rotor gyroscopic torque (default none).
    """
    _check_form(form)
    tau_B = np.asarray(tau_B, dtype=np.float64)
    C = C_matrix(eta, eta_dot, params, form)
    if form == "paper":
        generalised = tau_B
    else:
        if gamma is not None:
            tau_B = tau_B - np.asarray(gamma, dtype=np.float64)
        generalised = _matvec(np.swapaxes(W_eta(eta), -1, -2), tau_B)
    rhs = generalised - _matvec(C, np.asarray(eta_dot, dtype=np.float64))
    return np.linalg.solve(J_matrix(eta, params), rhs[..., None])[..., 0]


def body_torque(eta, eta_dot, eta_ddot_wanted, params: QuadParams | None = None) -> np.ndarray:
    """Body torque tau_B that gives wanted Euler-angle accelerations (Eq. 18 inverted, with E7).

    ``tau_B = W_eta^-T (J eta_ddot + C eta_dot)``, the torque the trajectory inversion of Section 5
    needs; without rotor gyroscopic torque (the feed-forward neglects it, as the paper does).
    """
    eta_dot = np.asarray(eta_dot, dtype=np.float64)
    generalised = _matvec(J_matrix(eta, params), np.asarray(eta_ddot_wanted, dtype=np.float64))
    generalised = generalised + _matvec(C_matrix(eta, eta_dot, params), eta_dot)
    W_T = np.swapaxes(W_eta(eta), -1, -2)
    return np.linalg.solve(W_T, generalised[..., None])[..., 0]


def eta_ddot_from_body(eta, nu, nu_dot, form: str = "corrected") -> np.ndarray:
    """Eq. 12: eta_ddot = d/dt(W_eta^-1) nu + W_eta^-1 nu_dot, from Newton-Euler's body rates."""
    nu = np.asarray(nu, dtype=np.float64)
    eta_dot = _matvec(W_eta_inv(eta), nu)
    return _matvec(W_eta_inv_dot(eta, eta_dot, form), nu) + _matvec(W_eta_inv(eta), nu_dot)


def rotational_energy(eta, eta_dot, params: QuadParams | None = None) -> np.ndarray:
    """E_rot = 1/2 eta_dot^T J eta_dot (Eq. 17 with E5), shape (...)."""
    eta_dot = np.asarray(eta_dot, dtype=np.float64)
    return 0.5 * np.einsum("...i,...i->...", eta_dot, _matvec(J_matrix(eta, params), eta_dot))
