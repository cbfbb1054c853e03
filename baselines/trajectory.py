"""The heuristic jounce trajectory of Section 5.1 (Eq. 28 with the corrected middle piece, E9).

A rest-to-rest move is planned in jounce (the fourth derivative of position) and integrated four
times, because high jounce means large rotor commands. One accelerating block of length 4b is three
half-sine lobes of jounce::

    s(t) =  a sin(pi t / b)                 0  <= t <= b
           -a sin(pi (t - b) / (2 b))        b  <= t <= 3b     (erratum E9)
            a sin(pi (t - 3b) / b)           3b <= t <= 4b     (the paper's a sin(pi t / b - 3 pi))

It raises the acceleration and brings it back to zero, leaving a constant velocity. A coast of
length c follows, then the negated block (the mirror image) brings the velocity back to zero, and
the vehicle holds its position. Closed forms (exact for this profile):

* peak jerk ``2 a b / pi`` (at t = b), peak acceleration ``a b^2 (pi + 4) / pi^2`` (at t = 2b);
* plateau velocity ``V = 3 a b^3 (pi^2 + 4) / pi^3``;
* leg length ``D = V (4b + c)``, hence the amplitude ``a = D pi^3 / (3 b^3 (pi^2 + 4)(4b + c))``.

Every piece's jounce is ``A sin(w tau)`` on its own clock tau, so position, velocity, acceleration
and jerk are closed-form polynomials plus sines; the values at the start of each piece are the
closed-form values at the end of the one before. Nothing is integrated numerically.

The profile itself is computed by :mod:`quadenv.sim.trajectory` (the one implementation, compiled for
the Track env's kernel); this module gives it the dataclass and numpy interface of the baselines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadenv.sim import trajectory as _reference

# The maths lives in quadenv.sim.trajectory, compiled for the env kernel; these are its numpy views.
# _piece is the plain-Python form of the same function, which also takes arrays.
_piece = getattr(_reference.piece, "py_func", _reference.piece)
_amplitude = getattr(_reference.amplitude_for_distance, "py_func", _reference.amplitude_for_distance)
unit_profile = _reference.unit_profile


def _positive(name: str, value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class TrajectorySample:
    """A reference at some times: each field has shape (...) for a profile, (..., 3) for a leg."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    jounce: np.ndarray


@dataclass(frozen=True)
class JounceProfile:
    """The one-dimensional rest-to-rest jounce profile of Eq. 28 (with E9) and its mirror image.

    a: jounce amplitude [m/s^4] (negative flies backwards); b: lobe length [s]; c: coast [s].
    The paper's example (Figures 10-13) is ``JounceProfile(a=1.0, b=0.5, c=2.0)``.
    """

    a: float
    b: float
    c: float = 0.0

    def __post_init__(self) -> None:
        a = float(self.a)
        if not math.isfinite(a):
            raise ValueError(f"a must be finite, got {self.a!r}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", _positive("b", self.b))
        c = float(self.c)
        if not (math.isfinite(c) and c >= 0.0):
            raise ValueError(f"c must be a non-negative finite number, got {self.c!r}")
        object.__setattr__(self, "c", c)

    @classmethod
    def for_distance(cls, distance: float, b: float, c: float = 0.0) -> JounceProfile:
        """The profile that flies ``distance`` [m]: ``a = D pi^3 / (3 b^3 (pi^2 + 4)(4b + c))``."""
        distance = float(distance)
        if not math.isfinite(distance):
            raise ValueError(f"distance must be finite, got {distance!r}")
        b = _positive("b", b)
        return cls(a=_amplitude(distance, b, float(c)), b=b, c=c)

    @property
    def duration(self) -> float:
        """Time from start to rest at the end, 8b + c [s]."""
        return 8.0 * self.b + self.c

    @property
    def peak_jerk(self) -> float:
        """Largest |jerk|, 2 |a| b / pi [m/s^3]."""
        return 2.0 * abs(self.a) * self.b / math.pi

    @property
    def peak_acceleration(self) -> float:
        """Largest |acceleration|, |a| b^2 (pi + 4) / pi^2 [m/s^2]."""
        return abs(self.a) * self.b**2 * (math.pi + 4.0) / math.pi**2

    @property
    def plateau_velocity(self) -> float:
        """Velocity during the coast, 3 a b^3 (pi^2 + 4) / pi^3 [m/s]."""
        return 3.0 * self.a * self.b**3 * (math.pi**2 + 4.0) / math.pi**3

    @property
    def distance(self) -> float:
        """Displacement from start to end, V (4b + c) [m]."""
        return self.plateau_velocity * (4.0 * self.b + self.c)

    def sample(self, t) -> TrajectorySample:
        """Position, velocity, acceleration, jerk and jounce at times t [s] (any shape)."""
        values = self.a * unit_profile(t, self.b, self.c)
        return TrajectorySample(*values)


@dataclass(frozen=True)
class JounceLeg:
    """A straight leg from ``start`` to ``end`` (3-D, [m]) flown with the jounce profile.

    The profile runs along the unit vector from start to end, beginning at ``t_start`` [s]; its
    amplitude is designed for the leg length (:meth:`JounceProfile.for_distance`). A leg of zero
    length holds ``start``.
    """

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    b: float
    c: float = 0.0
    t_start: float = 0.0

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be three finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        object.__setattr__(self, "b", _positive("b", self.b))
        c = float(self.c)
        if not (math.isfinite(c) and c >= 0.0):
            raise ValueError(f"c must be a non-negative finite number, got {self.c!r}")
        object.__setattr__(self, "c", c)
        if not math.isfinite(float(self.t_start)):
            raise ValueError(f"t_start must be finite, got {self.t_start!r}")
        object.__setattr__(self, "t_start", float(self.t_start))

    @property
    def profile(self) -> JounceProfile:
        """The one-dimensional profile along :attr:`direction`."""
        return JounceProfile.for_distance(self.length, self.b, self.c)

    @property
    def length(self) -> float:
        """Distance from start to end [m]."""
        return float(np.linalg.norm(np.subtract(self.end, self.start)))

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from start to end (zero for a leg of zero length), shape (3,)."""
        delta = np.subtract(self.end, self.start)
        length = np.linalg.norm(delta)
        return delta / length if length > 0.0 else np.zeros(3)

    @property
    def t_end(self) -> float:
        """Time at which the leg comes to rest at ``end`` [s]."""
        return self.t_start + self.profile.duration

    def sample(self, t) -> TrajectorySample:
        """The reference at times t [s] (shape (...)); every field has shape (..., 3)."""
        t = np.asarray(t, dtype=np.float64)
        start = np.broadcast_to(self.start, (*t.shape, 3))
        end = np.broadcast_to(self.end, (*t.shape, 3))
        return leg_reference(start, end, t - self.t_start, self.b, self.c)


def leg_amplitude(distance, b, c) -> np.ndarray:
    """Jounce amplitude [m/s^4] that flies ``distance`` [m]: ``D pi^3 / (3 b^3 (pi^2 + 4)(4b + c))``.

    Broadcasts; the array form of :meth:`JounceProfile.for_distance`.
    """
    return _amplitude(np.asarray(distance), np.asarray(b, dtype=np.float64), np.asarray(c))


def leg_reference(start, end, t, b, c) -> TrajectorySample:
    """References on many legs at once: leg i from start[i] to end[i] (..., 3), at its own time
    t[i] [s] since it began (...), with lobe length b and coast c (broadcast with t).

    The amplitude of each leg is designed for its length (:func:`leg_amplitude`).
    """
    start = np.asarray(start, dtype=np.float64)
    delta = np.asarray(end, dtype=np.float64) - start
    length = np.linalg.norm(delta, axis=-1)
    direction = np.divide(
        delta, length[..., None], out=np.zeros_like(delta), where=length[..., None] > 0
    )
    values = leg_amplitude(length, b, c) * unit_profile(t, b, c)  # (5, ...)
    along = values[..., None] * direction  # (5, ..., 3)
    return TrajectorySample(start + along[0], along[1], along[2], along[3], along[4])
