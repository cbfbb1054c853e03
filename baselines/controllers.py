"""The paper's controllers: the PD stabiliser (Eq. 23) and the integrated PD (Eqs. 29-30).

Both output a wrench ``[T, tau_phi, tau_theta, tau_psi]`` (thrust [N] along body z, body torques
[N m]); :func:`quadenv.sim.rotors.mix` turns it into rotor speeds (Eq. 24). Every function takes a
leading batch axis; angles in radians, Euler-angle rates ``eta_dot`` [rad/s] (obtain them from body
rates with :func:`quadenv.sim.lagrange.W_eta_inv`).

Gains are frozen dataclasses: :data:`TABLE2` (Section 4), :data:`TABLE3` (Section 5.2, verbatim)
and :data:`SHIPPED`, the integrated-PD gains for the corrected phi formula (erratum E12: with the
corrected formula, Table 3's ``K_y,P = 8.55`` drives y unstable), and :data:`CRAZYFLIE21`, the
same search's gains for the Crazyflie preset; :func:`stabiliser_gains` and
:func:`integrated_pd_gains` give a vehicle's. docs/paper-reproduction.md says how they were found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from quadenv.baselines.inversion import attitude_and_thrust, check_phi_formula
from quadenv.sim.params import QuadParams


def _triple(owner: str, name: str, value) -> tuple[float, float, float]:
    array = np.broadcast_to(np.asarray(value, dtype=np.float64), (3,))
    if not np.all(np.isfinite(array)) or np.any(array < 0.0):
        raise ValueError(f"{owner}.{name} must be three non-negative numbers, got {value!r}")
    return tuple(float(v) for v in array)


@dataclass(frozen=True)
class StabiliserGains:
    """Gains of the PD stabiliser, Eq. 23. Defaults: Table 2.

    Attitude gains are per axis (phi, theta, psi), in 1/s^2 (``*_p``) and 1/s (``*_d``): they are
    multiplied by the moment of inertia to give a torque.
    """

    z_p: float = 1.5
    z_d: float = 2.5
    attitude_p: tuple[float, float, float] = (6.0, 6.0, 6.0)
    attitude_d: tuple[float, float, float] = (1.75, 1.75, 1.75)

    def __post_init__(self) -> None:
        for name in ("z_p", "z_d"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"StabiliserGains.{name} must be a non-negative number, got {value!r}")
            object.__setattr__(self, name, value)
        for name in ("attitude_p", "attitude_d"):
            object.__setattr__(self, name, _triple("StabiliserGains", name, getattr(self, name)))


@dataclass(frozen=True)
class IntegratedPDGains:
    """Gains of the integrated PD: Eq. 29 per position axis (x, y, z), Eq. 30 per angle.

    ``position_p`` [1/s^2], ``position_d`` [1/s], ``position_dd`` [-] act on the errors of
    position, velocity and acceleration; ``attitude_p`` [1/s^2] and ``attitude_d`` [1/s] as in
    :class:`StabiliserGains`.
    """

    position_p: tuple[float, float, float]
    position_d: tuple[float, float, float]
    position_dd: tuple[float, float, float]
    attitude_p: tuple[float, float, float]
    attitude_d: tuple[float, float, float]

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _triple("IntegratedPDGains", f.name, getattr(self, f.name)))


TABLE2 = StabiliserGains()
"""Table 2: the PD stabiliser of Section 4."""

TABLE3 = IntegratedPDGains(
    position_p=(1.85, 8.55, 1.85),
    position_d=(0.75, 0.75, 0.75),
    position_dd=(1.0, 1.0, 1.0),
    attitude_p=(3.0, 3.0, 3.0),
    attitude_d=(0.75, 0.75, 0.75),
)
"""Table 3, verbatim: stable with the printed phi formula only (erratum E12)."""

SHIPPED = IntegratedPDGains(
    position_p=(6.0, 6.0, 6.0),
    position_d=(3.6, 3.6, 4.0),
    position_dd=(0.25, 0.25, 0.25),
    attitude_p=(20.0, 20.0, 15.0),
    attitude_d=(10.0, 10.0, 8.0),
)
"""Integrated-PD gains for the corrected phi formula, found by the search of
:mod:`quadenv.baselines.tuning` and rounded (docs/paper-reproduction.md)."""

CRAZYFLIE21 = IntegratedPDGains(
    position_p=(6.5, 6.5, 5.0),
    position_d=(3.5, 3.5, 4.0),
    position_dd=(0.25, 0.25, 0.25),
    attitude_p=(20.0, 20.0, 15.0),
    attitude_d=(11.0, 11.0, 8.0),
)
"""Integrated-PD gains for the Crazyflie preset (``QuadParams.preset("crazyflie21")``), found
by the same search on that vehicle and rounded the same way (docs/paper-reproduction.md)."""

# The gains of each vehicle preset (quadenv.sim.params.PRESETS). Table 2 serves both: Eq. 23
# multiplies its gains by the vehicle's mass and inertia, so the same gains give the same closed
# loop on any vehicle (docs/paper-reproduction.md).
STABILISER_GAINS = {"luukkonen2011": TABLE2, "crazyflie21": TABLE2}
INTEGRATED_PD_GAINS = {"luukkonen2011": SHIPPED, "crazyflie21": CRAZYFLIE21}


def preset_name(params: QuadParams | None) -> str | None:
    """The name of the preset that ``params`` are (None: Table 1's), or None for another vehicle."""
    return QuadParams.resolve(params).preset_name


def stabiliser_gains(params: QuadParams | None = None) -> StabiliserGains:
    """The PD stabiliser's gains for the vehicle ``params``: its preset's, else Table 2."""
    return STABILISER_GAINS.get(preset_name(params), TABLE2)


def integrated_pd_gains(params: QuadParams | None = None) -> IntegratedPDGains:
    """The integrated PD's gains for the vehicle ``params``: its preset's (:data:`SHIPPED` on
    Table 1, :data:`CRAZYFLIE21` on the Crazyflie), else :data:`SHIPPED`."""
    return INTEGRATED_PD_GAINS.get(preset_name(params), SHIPPED)


def pd_stabiliser(
    z,
    z_dot,
    eta,
    eta_dot,
    params: QuadParams | None = None,
    gains: StabiliserGains = TABLE2,
    *,
    z_d=0.0,
    z_d_dot=0.0,
    eta_d=(0.0, 0.0, 0.0),
    eta_d_dot=(0.0, 0.0, 0.0),
) -> np.ndarray:
    """The PD stabiliser of Eq. 23: thrust for altitude, torques for the three angles.

    z, z_dot: (...); eta, eta_dot: (..., 3). Returns the wrench, shape (..., 4).
    """
    params = params or QuadParams()
    eta = np.asarray(eta, dtype=np.float64)
    eta_dot = np.asarray(eta_dot, dtype=np.float64)
    z_err = np.asarray(z_d, dtype=np.float64) - np.asarray(z, dtype=np.float64)
    z_dot_err = np.asarray(z_d_dot, dtype=np.float64) - np.asarray(z_dot, dtype=np.float64)
    tilt = np.cos(eta[..., 0]) * np.cos(eta[..., 1])
    thrust = (params.g + gains.z_d * z_dot_err + gains.z_p * z_err) * params.m / tilt  # Eq. 23
    tau = attitude_pd(eta_d, eta_d_dot, eta, eta_dot, gains.attitude_p, gains.attitude_d, params)
    return np.concatenate([np.broadcast_to(thrust, tau.shape[:-1])[..., None], tau], axis=-1)


def attitude_pd(eta_c, eta_c_dot, eta, eta_dot, k_p, k_d, params: QuadParams) -> np.ndarray:
    """Eqs. 23 and 30: ``tau = I (K_P (eta_c - eta) + K_D (eta_c_dot - eta_dot))``, shape (..., 3)."""
    eta = np.asarray(eta, dtype=np.float64)
    err = np.asarray(eta_c, dtype=np.float64) - eta
    err_dot = np.asarray(eta_c_dot, dtype=np.float64) - np.asarray(eta_dot, dtype=np.float64)
    # Yaw errors are taken the short way round, so a heading of 359 degrees is 1 degree off 0.
    err[..., 2] = np.mod(err[..., 2] + np.pi, 2.0 * np.pi) - np.pi
    return params.inertia * (np.asarray(k_p) * err + np.asarray(k_d) * err_dot)


def position_demand(reference, position, velocity, acceleration, gains: IntegratedPDGains) -> np.ndarray:
    """Eq. 29: ``d_i = K_i,P e_i + K_i,D e_i' + K_i,DD e_i''``, shape (..., 3).

    reference: a :class:`~quadenv.baselines.trajectory.TrajectorySample` (fields (..., 3)); position,
    velocity, acceleration: the vehicle's, inertial, (..., 3).
    """
    return (
        np.asarray(gains.position_p) * (reference.position - position)
        + np.asarray(gains.position_d) * (reference.velocity - velocity)
        + np.asarray(gains.position_dd) * (reference.acceleration - acceleration)
    )


class IntegratedPD:
    """The integrated PD of Section 5.2 for a batch of ``num_envs`` vehicles.

    Each call: Eq. 29 gives d from the errors in position, velocity and acceleration; Eq. 26 gives
    the commanded roll, pitch and thrust (``phi_formula="corrected"``, E8, or ``"paper"``);
    Eq. 30 gives the torques. The controller keeps two things between calls, per env:

    * the commanded angles of the previous call, whose difference quotient is Eq. 30's
      ``phi_c_dot, theta_c_dot`` (the paper differentiates numerically; a commanded angle depends on
      the measured acceleration, so it has no closed-form derivative);
    * the previous velocity, whose difference quotient estimates the present acceleration of
      Eq. 29 unless the caller passes it. The first call after a reset uses the model at hover
      thrust instead, ``g (R e_3 - e_3) - A v / m``.

    ``dt`` is the time between calls [s]. A difference quotient above ``max_acceleration``
    [m/s^2] (default 4 g, beyond what the vehicle can do) means the velocity jumped, as at the
    start of a new episode that nobody announced: that env then starts afresh.
    """

    def __init__(
        self,
        params: QuadParams | None = None,
        gains: IntegratedPDGains = SHIPPED,
        *,
        dt: float,
        phi_formula: str = "corrected",
        num_envs: int = 1,
        max_acceleration: float | None = None,
    ) -> None:
        check_phi_formula(phi_formula)
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number, got {dt!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if not isinstance(gains, IntegratedPDGains):
            raise ValueError(f"gains must be an IntegratedPDGains, got {gains!r}")
        self.params = params or QuadParams()
        self.gains = gains
        self.dt = float(dt)
        self.phi_formula = phi_formula
        self.num_envs = int(num_envs)
        self.max_acceleration = (
            4.0 * self.params.g if max_acceleration is None else float(max_acceleration)
        )
        if not self.max_acceleration > 0.0:
            raise ValueError(f"max_acceleration must be positive, got {max_acceleration!r}")
        self._eta_c_prev = np.zeros((self.num_envs, 2))
        self._velocity_prev = np.zeros((self.num_envs, 3))
        self._fresh = np.ones(self.num_envs, dtype=bool)

    def reset(self, mask=None) -> None:
        """Forget the memory of all envs, or of those where ``mask`` (num_envs,) is True."""
        if mask is None:
            self._fresh[:] = True
        else:
            self._fresh |= np.asarray(mask, dtype=bool).reshape(self.num_envs)

    def memory(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the remembered velocity (num_envs, 3) and commanded roll, pitch (num_envs, 2)."""
        return self._velocity_prev.copy(), self._eta_c_prev.copy()

    def set_memory(self, velocity_prev, eta_c_prev) -> None:
        """Set the memory of every env, as if the previous call had seen these values."""
        self._velocity_prev = np.array(velocity_prev, dtype=np.float64).reshape(self.num_envs, 3)
        self._eta_c_prev = np.array(eta_c_prev, dtype=np.float64).reshape(self.num_envs, 2)
        self._fresh[:] = False

    def __call__(self, position, velocity, eta, eta_dot, reference, psi_d=0.0, acceleration=None):
        """The wrench (num_envs, 4) for vehicles at position, velocity, eta, eta_dot (num_envs, 3).

        reference: a TrajectorySample with fields (num_envs, 3) (or (3,), shared); psi_d: the
        wanted yaw [rad], held; acceleration (num_envs, 3): the present acceleration if known.
        """
        position, velocity, eta, eta_dot = (
            np.asarray(v, dtype=np.float64).reshape(self.num_envs, 3)
            for v in (position, velocity, eta, eta_dot)
        )
        p = self.params
        fresh = self._fresh.copy()
        if acceleration is None:
            acceleration = (velocity - self._velocity_prev) / self.dt
            fresh |= np.linalg.norm(acceleration, axis=-1) > self.max_acceleration
            if np.any(fresh):
                acceleration[fresh] = self._hover_model_acceleration(eta[fresh], velocity[fresh])
        acceleration = np.asarray(acceleration, dtype=np.float64).reshape(self.num_envs, 3)
        d = position_demand(reference, position, velocity, acceleration, self.gains)  # Eq. 29
        psi_d = np.broadcast_to(np.asarray(psi_d, dtype=np.float64), (self.num_envs,))
        phi_c, theta_c, thrust = attitude_and_thrust(d, psi_d, p, self.phi_formula)  # Eq. 26
        eta_c = np.stack([phi_c, theta_c], axis=-1)
        eta_c_dot = np.where(fresh[:, None], 0.0, (eta_c - self._eta_c_prev) / self.dt)
        self._eta_c_prev = eta_c
        self._velocity_prev = velocity.copy()
        self._fresh[:] = False
        zero = np.zeros(self.num_envs)
        tau = attitude_pd(  # Eq. 30
            np.stack([phi_c, theta_c, psi_d], axis=-1),
            np.stack([eta_c_dot[:, 0], eta_c_dot[:, 1], zero], axis=-1),
            eta,
            eta_dot,
            self.gains.attitude_p,
            self.gains.attitude_d,
            p,
        )
        return np.concatenate([thrust[:, None], tau], axis=-1)

    def _hover_model_acceleration(self, eta, velocity):
        from quadenv.sim.dynamics import rotation_matrix

        p = self.params
        b3 = rotation_matrix(eta)[..., :, 2]
        return p.g * (b3 - np.array([0.0, 0.0, 1.0])) - p.drag * velocity / p.m
