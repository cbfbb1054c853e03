"""The three action modes: how a normalised action in [-1, 1]^4 becomes rotor speeds.

Every mode's action space is ``Box(-1, 1, (4,), float32)``; actions outside it are clipped.

``"rotor_speeds"``
    ``omega_i = omega_min + (a_i + 1) / 2 (omega_max - omega_min)``: the four rotor speeds over
    their full range, in the rotor order of :mod:`quadenv.sim.conventions`.
``"thrust_torque"``
    ``T = T_min + (a_0 + 1) / 2 (T_max - T_min)`` and ``tau = a_1:4 * tau_max`` with
    ``tau_max = (max_roll_torque, max_pitch_torque, max_yaw_torque)`` of :class:`QuadParams`;
    then the Eq. 24 mixer with its saturation policy (:func:`quadenv.sim.rotors.mix`). With the default
    parameters a_0 = 0 is a thrust of 1.005 m g, close to hover.
``"thrust_rates"``
    Thrust as above and body-rate set-points ``nu_c = a_1:4 * rate_max`` [rad/s], tracked by the
    inner rate loop of :class:`RateLoop` at every physics step: the interface of real flight
    controllers.

The mapping uses the *nominal* parameters of the env (what a flight controller knows); the physics
uses the true ones, which domain randomisation may change. The ``encode_*`` functions invert the
mapping, so scripted controllers that compute rotor speeds, a wrench or rate set-points can act
through any mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadenv.sim import params as _params
from quadenv.sim.params import QuadParams

ACTION_MODES = ("rotor_speeds", "thrust_torque", "thrust_rates")
ROTOR_SPEEDS, THRUST_TORQUE, THRUST_RATES = range(len(ACTION_MODES))


@dataclass(frozen=True)
class RateLoop:
    """The inner body-rate loop of the ``"thrust_rates"`` mode.

    ``tau_B = I K (nu_c - nu) + nu x (I nu)``: a proportional loop on each axis that also cancels
    the rigid body's gyroscopic coupling, so each rate follows its set-point as a first-order lag of
    time constant 1/K (50 ms on roll and pitch, 100 ms on yaw with the defaults), well inside
    the stability bound K dt < 2 of a loop run at the physics rate (K dt = 0.2 at 100 Hz); the
    ``thrust_rates`` envs refuse gains past it (:func:`check_rate_loop_stable`).
    ``rate_max`` is the set-point of a full action [rad/s].
    """

    gain: tuple[float, float, float] = (20.0, 20.0, 10.0)
    rate_max: tuple[float, float, float] = (6.0, 6.0, 3.0)

    def __post_init__(self) -> None:
        for name in ("gain", "rate_max"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,) or not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise ValueError(f"RateLoop.{name} must be three positive numbers, got {value!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))


def check_rate_loop_stable(rate_loop: RateLoop, h: float) -> None:
    """``ValueError`` unless the rate loop, run at every physics step of ``h`` seconds, is stable:
    each rate's error shrinks by the factor ``1 - K h`` per step, so ``K h`` must stay below 2."""
    for axis, gain in zip("pqr", rate_loop.gain):
        if gain * h >= 2.0:
            raise ValueError(
                f"rate_loop.gain {gain} on {axis} makes the rate loop unstable at the physics step "
                f"dt / substeps = {h} s (K dt = {gain * h:g}, must be below 2): lower the gain or "
                "raise substeps"
            )


def check_mode(action_mode: str) -> int:
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
    return ACTION_MODES.index(action_mode)


# The limits come from their one home in quadenv.sim.params, which the env kernel's decoding also
# calls (compiled, as quadenv.sim.rotors.thrust_range and torque_spans).
def thrust_range(params: QuadParams) -> tuple[float, float]:
    """(min_thrust, max_thrust) [N] of ``params``."""
    return _params.thrust_range(params.as_tuple())


def torque_max(params: QuadParams) -> np.ndarray:
    """(max_roll_torque, max_pitch_torque, max_yaw_torque) [N m] of ``params``, shape (3,)."""
    return np.array(_params.torque_spans(params.as_tuple()))


def _thrust_to_unit(thrust, params: QuadParams):
    t_min, t_max = thrust_range(params)
    return 2.0 * (np.asarray(thrust, dtype=np.float64) - t_min) / (t_max - t_min) - 1.0


def encode_rotor_speeds(omega, params: QuadParams) -> np.ndarray:
    """The ``"rotor_speeds"`` action for rotor speeds omega [rad/s], shape (..., 4), clipped."""
    omega = np.asarray(omega, dtype=np.float64)
    a = 2.0 * (omega - params.omega_min) / (params.omega_max - params.omega_min) - 1.0
    return np.clip(a, -1.0, 1.0).astype(np.float32)


def encode_thrust_torque(wrench, params: QuadParams) -> np.ndarray:
    """The ``"thrust_torque"`` action for ``[T, tau_phi, tau_theta, tau_psi]``, shape (..., 4)."""
    wrench = np.asarray(wrench, dtype=np.float64)
    a = np.empty(wrench.shape)
    a[..., 0] = _thrust_to_unit(wrench[..., 0], params)
    a[..., 1:] = wrench[..., 1:] / torque_max(params)
    return np.clip(a, -1.0, 1.0).astype(np.float32)


def encode_thrust_rates(thrust, rates, rate_loop: RateLoop, params: QuadParams) -> np.ndarray:
    """The ``"thrust_rates"`` action for a thrust [N] (...) and rate set-points [rad/s] (..., 3)."""
    rates = np.asarray(rates, dtype=np.float64)
    a = np.empty((*rates.shape[:-1], 4))
    a[..., 0] = _thrust_to_unit(thrust, params)
    a[..., 1:] = rates / np.asarray(rate_loop.rate_max)
    return np.clip(a, -1.0, 1.0).astype(np.float32)


def rates_for_torque(tau_B, nu, rate_loop: RateLoop, params: QuadParams) -> np.ndarray:
    """Rate set-points that make the inner loop apply body torque tau_B at body rates nu.

    Inverts ``tau_B = I K (nu_c - nu) + nu x I nu``: ``nu_c = nu + (tau_B - nu x I nu) / (I K)``.
    Shapes (..., 3).
    """
    nu = np.asarray(nu, dtype=np.float64)
    inertia = params.inertia
    coupling = np.cross(nu, inertia * nu)
    return nu + (np.asarray(tau_B, dtype=np.float64) - coupling) / (inertia * np.asarray(rate_loop.gain))


def encode_wrench(wrench, action_mode: str, params: QuadParams, rate_loop: RateLoop, nu=None):
    """The action of ``action_mode`` that asks for ``wrench`` = [T, tau_phi, tau_theta, tau_psi].

    For ``"rotor_speeds"`` through the mixer (:func:`quadenv.sim.rotors.mix`); for ``"thrust_rates"``
    the body rates nu (..., 3) are needed, to turn the torque into a rate set-point.
    """
    mode = check_mode(action_mode)
    wrench = np.asarray(wrench, dtype=np.float64)
    if mode == THRUST_TORQUE:
        return encode_thrust_torque(wrench, params)
    if mode == ROTOR_SPEEDS:
        from quadenv.sim.rotors import mix

        return encode_rotor_speeds(mix(wrench, params), params)
    if nu is None:
        raise ValueError("nu (body rates) is needed to encode a wrench as a thrust_rates action")
    rates = rates_for_torque(wrench[..., 1:], nu, rate_loop, params)
    return encode_thrust_rates(wrench[..., 0], rates, rate_loop, params)
