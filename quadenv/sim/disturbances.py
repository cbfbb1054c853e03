"""Disturbances and variation: wind and gusts, the ground effect, observation noise, gyro bias,
motor lag, domain randomisation, action latency and observation delay.

All off by default, so the default env is the paper's model. One frozen dataclass configures
them, from keyword arguments (``gymnasium.make(id, disturbances={...})``) or YAML.

Wind
    The air moves at ``wind_velocity + gust(t)`` [m/s, inertial]. The drag of Eq. 21 acts on the
    velocity relative to the air, ``-A (xi_dot - v_air)``, so the wind enters the dynamics as the
    external force ``F = diag(Ax, Ay, Az) v_air`` (the paper's "random and unmodelled forces").
    A vehicle at rest in a steady wind of 1 m/s feels 0.25 N, a 5 % of its weight.
Gusts
    Each component of ``gust`` is an Ornstein-Uhlenbeck process with stationary standard
    deviation ``gust_std`` [m/s] and correlation time ``gust_timescale`` [s], drawn from its
    stationary law at reset and updated exactly once per control step:
    ``g <- g exp(-dt / tau) + gust_std sqrt(1 - exp(-2 dt / tau)) N(0, 1)``.
Ground effect
    ``ground_effect_radius = R`` [m], the rotor radius: near the floor, the lower face of the
    env's flight volume, each rotor's thrust ``k w_i^2`` is multiplied by Cheeseman and Bennett's
    ``1 / (1 - (R / 4 h_i)^2)`` at the rotor's height h_i above the floor (its arm's vertical part
    included, so a tilted vehicle's lower rotors lift more), held at its value for h = R / 2
    (4/3) below that; the yaw torques are unchanged (quadenv.sim.rotors.ground_factors). 0: off.
    Far above the floor (h > 5 R) it changes the thrust by under 0.3 %.
Observation noise
    Gaussian, standard deviation ``observation_noise_std`` (in the units of each entry), added to
    every physical observation entry (not to the actions, ``error_integral`` or
    ``checkpoint_progress``; the integral sums the noisy goal error): one of
    numpy's float32 normals per entry and step (``standard_normal(dtype=numpy.float32)``, the
    observation's precision) from the env's generator, times the standard deviation in float32.
Gyro bias
    ``gyro_bias_std`` [rad/s]: each episode draws a bias per body axis, ``N(0, gyro_bias_std^2)``,
    constant through the episode, added to the observed body rates (the ``rates`` entry, or the
    ``gyro`` entry of ``observation_mode="imu"``) before the observation noise: the slowly
    drifting offset of a MEMS gyroscope, which a controller must not integrate into its attitude.
Motor lag
    ``motor_tau`` [s] overrides ``QuadParams.motor_tau`` of the simulated vehicle (None keeps it).
    ``motor_tau_range = (lo, hi)`` [s] draws each episode's instead, uniform in [lo, hi]
    (``lo + (hi - lo) u``); the flight controller's model keeps the nominal vehicle's.
Domain randomisation
    At every reset the simulated vehicle's mass, inertia (one factor for Ixx, Iyy, Izz), k and b
    are drawn as ``nominal * (1 + U(-f, f))`` with the fractions ``mass_range``, ``inertia_range``,
    ``k_range`` and ``b_range``. The controller side (action mapping, mixer, rate loop) keeps the
    nominal values, as a real flight controller would.
Action latency
    ``action_delay = d`` control steps (0 to MAX_DELAY): the action given at step t is applied at
    step t + d; the first d steps of an episode apply the hover action. The vehicle flies
    ``a_applied(t) = a(t - d)``, while the reward's effort term and the ``last_action``
    observation see the action as given (what the policy controls). A pair ``(lo, hi)`` draws
    each episode's d uniformly among lo..hi (``lo + floor((hi - lo + 1) u)``).
Observation delay
    ``observation_delay = d`` control steps (0 to MAX_DELAY): the observation at step t is the
    task's observation of the state of step t - d (the start state for t < d), as a state
    estimate that lags the vehicle; what the controller knows of itself is current (its task's
    progress, the reference at the present time, the ``last_action``). Termination, reward and
    ``info["state"]`` use the true present state. A pair draws per episode as for the latency.

Draws at an episode start, in this order after the start state: the vehicle (4 uniforms, where
any fraction is above 0), the motor lag (1 uniform, with ``motor_tau_range``), the gust (3
normals, where gusts blow), the action delay and the observation delay (1 uniform each, where its
pair spans more than one value), the gyro bias (3 normals, where ``gyro_bias_std`` is above 0).
Each is drawn only where it is on, so switching one on leaves every other's numbers as they were.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadenv.config import check_number, check_vector, from_mapping

# Wind, gust and noise levels beyond these are refused: far past any weather a quadcopter of this
# size flies in (100 m/s is a category-5 hurricane's wind), and they keep the forces finite.
WIND_LIMIT = 100.0  # [m/s] per axis of wind_velocity, and gust_std
NOISE_LIMIT = 100.0  # observation_noise_std (in the units of each entry) and gyro_bias_std [rad/s]
RADIUS_LIMIT = 10.0  # [m] ground_effect_radius: a rotor as wide as a helicopter's
MAX_DELAY = 5  # [control steps] action_delay and observation_delay: 50 ms at 100 Hz


def _delay_range(name: str, value) -> tuple[int, int]:
    """``(lo, hi)`` of a delay given as a count or a pair of counts within 0..MAX_DELAY."""
    pair = value if isinstance(value, (tuple, list)) else (value, value)
    ok = len(pair) == 2 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v <= MAX_DELAY
        for v in pair
    )
    if not ok or pair[0] > pair[1]:
        raise ValueError(
            f"Disturbances.{name} must be a whole number of control steps within 0..{MAX_DELAY}, or"
            f" a pair (lo, hi) of them with lo <= hi, got {value!r}"
        )
    return int(pair[0]), int(pair[1])


@dataclass(frozen=True)
class Disturbances:
    """Wind, gusts, the ground effect, observation noise, gyro bias, motor lag, domain
    randomisation, action latency and observation delay (module docstring)."""

    wind_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std: float = 0.0
    gust_timescale: float = 1.0
    observation_noise_std: float = 0.0
    motor_tau: float | None = None
    mass_range: float = 0.0
    inertia_range: float = 0.0
    k_range: float = 0.0
    b_range: float = 0.0
    motor_tau_range: tuple[float, float] | None = None
    action_delay: int | tuple[int, int] = 0
    observation_delay: int | tuple[int, int] = 0
    gyro_bias_std: float = 0.0
    ground_effect_radius: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        wind = check_vector("Disturbances.wind_velocity", self.wind_velocity)
        if any(abs(v) > WIND_LIMIT for v in wind):
            raise ValueError(
                f"Disturbances.wind_velocity must be within +-{WIND_LIMIT:g} m/s per axis, got {wind}"
            )
        set_(self, "wind_velocity", wind)
        gust_std = check_number("Disturbances.gust_std", self.gust_std, low=0.0, high=WIND_LIMIT)
        set_(self, "gust_std", gust_std)
        set_(
            self,
            "gust_timescale",
            check_number("Disturbances.gust_timescale", self.gust_timescale, low=0.0, low_open=True),
        )
        set_(
            self,
            "observation_noise_std",
            check_number(
                "Disturbances.observation_noise_std",
                self.observation_noise_std,
                low=0.0,
                high=NOISE_LIMIT,
            ),
        )
        set_(
            self,
            "gyro_bias_std",
            check_number("Disturbances.gyro_bias_std", self.gyro_bias_std, low=0.0, high=NOISE_LIMIT),
        )
        radius = check_number(
            "Disturbances.ground_effect_radius", self.ground_effect_radius, low=0.0, high=RADIUS_LIMIT
        )
        set_(self, "ground_effect_radius", radius)
        if self.motor_tau is not None:
            set_(self, "motor_tau", check_number("Disturbances.motor_tau", self.motor_tau, low=0.0))
        for name in ("mass_range", "inertia_range", "k_range", "b_range"):
            # below 1, so that a randomised mass, inertia or rotor constant stays positive
            value = check_number(f"Disturbances.{name}", getattr(self, name), low=0.0, high=0.9)
            set_(self, name, value)
        if self.motor_tau_range is not None:
            lo, hi = check_vector("Disturbances.motor_tau_range", self.motor_tau_range, size=2)
            if not 0.0 <= lo <= hi:
                raise ValueError(
                    "Disturbances.motor_tau_range must be (lo, hi) seconds with 0 <= lo <= hi, got"
                    f" {self.motor_tau_range!r}"
                )
            if self.motor_tau is not None:
                raise ValueError(
                    "Disturbances.motor_tau and Disturbances.motor_tau_range exclude each other:"
                    " give one fixed motor lag or a range to draw it from"
                )
            set_(self, "motor_tau_range", (lo, hi))
        set_(self, "action_delay", _delay_range("action_delay", self.action_delay))
        set_(self, "observation_delay", _delay_range("observation_delay", self.observation_delay))

    @property
    def has_wind(self) -> bool:
        return any(v != 0.0 for v in self.wind_velocity) or self.gust_std > 0.0

    @property
    def randomises(self) -> bool:
        return any(getattr(self, n) > 0.0 for n in ("mass_range", "inertia_range", "k_range", "b_range"))

    @property
    def vehicles_differ(self) -> bool:
        """Whether each episode draws its own vehicle (randomisation or a motor-lag range)."""
        return self.randomises or self.motor_tau_range is not None

    @classmethod
    def from_dict(cls, values) -> Disturbances:
        return from_mapping(cls, values, "disturbances")
