"""What the tasks share: reward weights, the start distribution, the flight limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadenv.config import check_number
from quadenv.tasks.terms import REWARD_TERMS


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms; the reward is their weighted sum.

    Per control step: ``alive`` (constant), ``position`` (minus the distance to the goal [m]),
    ``progress`` (the decrease of that distance over the step [m]), ``reach`` (1 when a checkpoint
    is reached), ``attitude`` (minus ``1 - cos`` of the rotation angle between the body and the
    level, yaw-0 attitude), ``rates`` (minus the norm of the body rates [rad/s]), ``effort``
    (minus the squared distance of the action from the hover action), ``crash`` (minus 1 on a
    crash termination), ``proximity`` (``1 / (1 + (d / proximity_scale)^2)`` of the distance d
    to the goal: a bounded shaping of the squared error, ``1 - d^2 / proximity_scale^2`` near the
    goal, so it ranks flights by the mean-square error that the RMS position error measures;
    between 0 and 1, so it never pays a vehicle to end its episode, and its slope only fades as
    ``1 / d^3`` far away), ``velocity`` (minus the speed [m/s]), ``approach`` (the increase of
    the proximity over the step, to the goal of the step's start: a potential-based shaping,
    which changes no optimal policy, yet pays for the last centimetres to a checkpoint).

    ``proximity_scale`` [m] is the length scale of ``proximity`` and ``approach`` (1 mm to 1e6 m),
    not a weight.
    """

    alive: float = 0.0
    position: float = 0.0
    progress: float = 0.0
    reach: float = 0.0
    attitude: float = 0.0
    rates: float = 0.0
    effort: float = 0.0
    crash: float = 0.0
    proximity: float = 0.0
    velocity: float = 0.0
    approach: float = 0.0
    proximity_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in REWARD_TERMS:
            object.__setattr__(
                self, name, check_number(f"reward weight {name}", getattr(self, name), low=0.0)
            )
        # a millimetre at least: 1 / scale^2 stays finite, so the term is never 0 * inf at d = 0
        scale = check_number("reward.proximity_scale", self.proximity_scale, low=1e-3, high=1e6)
        object.__setattr__(self, "proximity_scale", scale)

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in REWARD_TERMS])


@dataclass(frozen=True)
class StartDistribution:
    """Uniform perturbation of the start state around the nominal start (each component drawn
    independently from ``np_random``): position per axis within ``position`` [m], each Euler angle
    within ``angle_deg`` [deg], each velocity component within ``velocity`` [m/s], each body rate
    within ``rate`` [rad/s]."""

    position: float = 1.0
    angle_deg: float = 10.0
    velocity: float = 0.1
    rate: float = 0.1

    def __post_init__(self) -> None:
        for name in ("position", "angle_deg", "velocity", "rate"):
            value = check_number(f"start.{name}", getattr(self, name), low=0.0)
            object.__setattr__(self, name, value)
        if self.angle_deg >= 45.0:
            raise ValueError(f"start.angle_deg must be below 45, got {self.angle_deg}")

    @property
    def half_widths(self) -> np.ndarray:
        """Half-width of the uniform perturbation of each of the 12 state components."""
        angle = np.deg2rad(self.angle_deg)
        return np.repeat([self.position, angle, self.velocity, self.rate], 3).astype(np.float64)

    def sample(self, rng: np.random.Generator, position) -> np.ndarray:
        """A 12-state around ``position``, at rest and at yaw 0 but for the perturbation (one draw
        of 12 uniforms from ``rng``)."""
        s = self.half_widths * (2.0 * rng.random(12) - 1.0)
        s[0:3] += np.asarray(position, dtype=np.float64)
        return s


def check_tilt_limit(tilt_limit_deg: float) -> float:
    """Validated tilt limit; below 90 degrees, where W_eta is singular (erratum E1)."""
    value = check_number("tilt_limit_deg", tilt_limit_deg, low=0.0, low_open=True)
    if value >= 90.0:
        raise ValueError(f"tilt_limit_deg must be below 90 (W_eta is singular there), got {value}")
    return value


def cos_deg(angle_deg: float) -> float:
    return math.cos(math.radians(angle_deg))
