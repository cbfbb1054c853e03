"""The heuristic feed-forward of Section 5: the model run backwards (Eqs. 25-27, with E7 and E8).

For a wanted trajectory xi(t) and yaw psi:

1. Eq. 27: ``d = xi_ddot + diag(A) xi_dot / m``, the acceleration the thrust must give besides
   gravity (drag compensated);
2. Eq. 26 (corrected, E8): with ``D = (d_x, d_y, d_z + g)``, ``R e_3 = D / |D|``::

       phi   = arcsin((d_x S_psi - d_y C_psi) / |D|)
       theta = atan2(d_x C_psi + d_y S_psi, d_z + g)
       T     = m D . R(phi, theta, psi) e_3      (= m |D| at these angles)

   ``phi_formula="paper"`` keeps the printed ``|D|^2`` in the denominator of phi, for reproducing
   the paper; the thrust is then the printed formula at the printed angles.
3. the Euler-angle rates and accelerations, here analytic: the jounce profile gives d, its first
   and second derivatives in closed form (jerk and jounce), and the chain rule does the rest;
4. the body torque from the Euler-Lagrange form with the generalised-force correction E7,
   ``tau_B = W_eta^-T (J eta_ddot + C eta_dot)`` (:func:`quadenv.sim.lagrange.body_torque`);
5. rotor speeds by Eq. 24 (:func:`quadenv.sim.rotors.mix`), the only place that knows rotors.

The yaw psi is held constant along the trajectory, as in the paper's examples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadenv.sim.dynamics import rotation_from_sincos_array
from quadenv.sim.lagrange import body_torque
from quadenv.sim.params import QuadParams

PHI_FORMULAS = ("corrected", "paper")


def check_phi_formula(phi_formula: str) -> None:
    if phi_formula not in PHI_FORMULAS:
        raise ValueError(f"phi_formula must be one of {PHI_FORMULAS}, got {phi_formula!r}")


def drag_compensated(acceleration, velocity, params: QuadParams) -> np.ndarray:
    """Eq. 27: ``d = xi_ddot + diag(A) xi_dot / m``, shape (..., 3)."""
    return np.asarray(acceleration, dtype=np.float64) + params.drag * np.asarray(velocity) / params.m


def attitude_and_thrust(d, psi, params: QuadParams, phi_formula: str = "corrected"):
    """Eq. 26: the roll, pitch and thrust that give ``d`` (..., 3) at yaw psi (...).

    Returns ``(phi, theta, T)``, each of shape (...).
    """
    check_phi_formula(phi_formula)
    d = np.asarray(d, dtype=np.float64)
    psi = np.asarray(psi, dtype=np.float64)
    dx, dy, dz_g = d[..., 0], d[..., 1], d[..., 2] + params.g
    s_psi, c_psi = np.sin(psi), np.cos(psi)
    norm2 = dx**2 + dy**2 + dz_g**2
    denominator = np.sqrt(norm2) if phi_formula == "corrected" else norm2  # E8
    phi = np.arcsin(np.clip((dx * s_psi - dy * c_psi) / denominator, -1.0, 1.0))
    theta = np.arctan2(dx * c_psi + dy * s_psi, dz_g)
    R = rotation_from_sincos_array(phi, theta, psi)  # Eq. 3; T = m D . R e_3
    # R_33 = cos(theta) cos(phi), multiplied as (d_z + g) cos(theta) cos(phi) from the left, the
    # order this feed-forward has always rounded in (dz_g * R[8] differs in the last bit)
    thrust = params.m * (dx * R[2] + dy * R[5] + dz_g * np.cos(theta) * np.cos(phi))
    return phi, theta, thrust


def attitude_derivatives(d, d_dot, d_ddot, psi, params: QuadParams, phi_formula: str = "corrected"):
    """First and second time derivatives of Eq. 26's phi and theta at constant yaw psi.

    d, d_dot, d_ddot: shape (..., 3). Returns ``(phi_dot, theta_dot, phi_ddot, theta_ddot)``.
    """
    check_phi_formula(phi_formula)
    d, d1, d2 = (np.asarray(v, dtype=np.float64) for v in (d, d_dot, d_ddot))
    D = d + np.array([0.0, 0.0, params.g])
    s_psi, c_psi = np.sin(psi), np.cos(psi)
    # In the frame turned by psi: u along the heading, w to its right, D_z up.
    u = D[..., 0] * c_psi + D[..., 1] * s_psi
    u1 = d1[..., 0] * c_psi + d1[..., 1] * s_psi
    u2 = d2[..., 0] * c_psi + d2[..., 1] * s_psi
    w = D[..., 0] * s_psi - D[..., 1] * c_psi
    w1 = d1[..., 0] * s_psi - d1[..., 1] * c_psi
    w2 = d2[..., 0] * s_psi - d2[..., 1] * c_psi
    z, z1, z2 = D[..., 2], d1[..., 2], d2[..., 2]
    # theta = atan2(u, z): theta' = N / M with N = u' z - u z', M = u^2 + z^2.
    N = u1 * z - u * z1
    N1 = u2 * z - u * z2
    M = u**2 + z**2
    M1 = 2.0 * (u * u1 + z * z1)
    theta1 = N / M
    theta2 = (N1 * M - N * M1) / M**2
    # phi = asin(q), q = w r^-n with r = |D|; n = 1 corrected, n = 2 as printed (E8).
    n = 1.0 if phi_formula == "corrected" else 2.0
    r = np.linalg.norm(D, axis=-1)
    r1 = np.einsum("...i,...i->...", D, d1) / r
    r2 = (np.einsum("...i,...i->...", d1, d1) + np.einsum("...i,...i->...", D, d2) - r1**2) / r
    R0 = r**-n
    R1 = -n * r ** (-n - 1.0) * r1
    R2 = n * (n + 1.0) * r ** (-n - 2.0) * r1**2 - n * r ** (-n - 1.0) * r2
    q = w * R0
    q1 = w1 * R0 + w * R1
    q2 = w2 * R0 + 2.0 * w1 * R1 + w * R2
    root = np.sqrt(1.0 - q**2)
    phi1 = q1 / root
    phi2 = q2 / root + q * q1**2 / root**3
    return phi1, theta1, phi2, theta2


@dataclass(frozen=True)
class FeedForward:
    """The feed-forward of a reference (fields of shape (..., 3) for vectors, (...) for scalars)."""

    eta: np.ndarray  # commanded (phi, theta, psi) [rad]
    eta_dot: np.ndarray  # their rates [rad/s]
    eta_ddot: np.ndarray  # their accelerations [rad/s^2]
    thrust: np.ndarray  # T [N]
    wrench: np.ndarray  # [T, tau_phi, tau_theta, tau_psi], body torques [N m], (..., 4)


def feedforward(reference, params: QuadParams | None = None, psi: float = 0.0, phi_formula="corrected"):
    """Thrust, attitude and body torques that fly ``reference`` (a TrajectorySample, fields (..., 3)).

    Eqs. 25-27 with the corrected phi (E8) and the body torque of E7; angle rates and accelerations
    analytic. Turn the wrench into rotor speeds with :func:`quadenv.sim.rotors.mix` (Eq. 24).
    """
    params = params or QuadParams()
    drag = params.drag / params.m
    d = drag_compensated(reference.acceleration, reference.velocity, params)  # Eq. 27
    d_dot = reference.jerk + drag * reference.acceleration
    d_ddot = reference.jounce + drag * reference.jerk
    phi, theta, thrust = attitude_and_thrust(d, psi, params, phi_formula)
    phi1, theta1, phi2, theta2 = attitude_derivatives(d, d_dot, d_ddot, psi, params, phi_formula)
    psi_arr = np.full_like(phi, float(psi))
    zero = np.zeros_like(phi)
    eta = np.stack([phi, theta, psi_arr], axis=-1)
    eta_dot = np.stack([phi1, theta1, zero], axis=-1)
    eta_ddot = np.stack([phi2, theta2, zero], axis=-1)
    tau_B = body_torque(eta, eta_dot, eta_ddot, params)  # E7
    wrench = np.concatenate([thrust[..., None], tau_B], axis=-1)
    return FeedForward(eta=eta, eta_dot=eta_dot, eta_ddot=eta_ddot, thrust=thrust, wrench=wrench)


def feedforward_rotor_speeds(reference, params: QuadParams | None = None, psi: float = 0.0):
    """Rotor speeds [rad/s] of the feed-forward (Eq. 24 via the mixer), shape (..., 4)."""
    from quadenv.sim.rotors import mix

    params = params or QuadParams()
    wrench = feedforward(reference, params, psi).wrench
    flat = wrench.reshape(-1, 4)
    return mix(flat, params).reshape(wrench.shape)
