"""Reference trajectories: the jounce legs of Section 5.1 (Eq. 28 with E9) and two periodic shapes.

The one implementation of the paper's jounce profile (``quadenv.baselines.trajectory`` wraps it
for numpy) and the reference that the Track task follows, as compiled per-env functions.

The jounce profile: a rest-to-rest move is planned in jounce (the fourth derivative of position)
and integrated four times. One accelerating block of length 4b is three half-sine lobes of jounce::

    s(t) =  a sin(pi t / b)                 0  <= t <= b
           -a sin(pi (t - b) / (2 b))        b  <= t <= 3b     (erratum E9)
            a sin(pi (t - 3b) / b)           3b <= t <= 4b     (the paper's a sin(pi t / b - 3 pi))

then a coast of length c and the negated block. Every piece's jounce is ``A sin(w tau)`` on its
own clock tau, so position ... jounce are closed-form polynomials plus sines, each piece starting
from the closed-form values at the end of the one before: nothing is integrated numerically. The
amplitude that flies a distance D is ``a = D pi^3 / (3 b^3 (pi^2 + 4)(4b + c))``.

:func:`reference_state` is the kernel's view of a trajectory: kind, waypoints and the packed
parameters ``tconf[base : base + TCONF_SIZE]`` (layout :data:`TCONF_FIELDS`, filled from a
``TrackTask`` by :func:`pack_parameters`). Kinds (:data:`TRAJECTORY_KINDS`):

* ``course`` and ``random``: jounce legs through the waypoints ``points[1:count]`` from
  ``points[0]``, flown one after the other from rest to rest, each of duration ``8 b + c_i`` with
  ``c_i = c``, or ``max(c, D_i / max_speed - 4 b)`` when ``max_speed > 0`` (the plateau speed
  ``D_i / (4 b + c_i)`` then stays at most ``max_speed``); before t = 0 the reference rests at
  ``points[0]``, after the last leg at ``points[count - 1]``.
* ``figure_eight``: ``r = r0 + (A sin th, B sin 2 th, 0)``, a figure eight of half-widths (A, B)
  crossing itself at its start ``r0 = points[0]``.
* ``helix``: ``r = r0 + (R sin th, R (1 - cos th), climb th / (2 pi))``, a circle of radius R
  through its start ``r0 = points[0]``, heading +x there, climbing ``climb`` per turn.

The periodic shapes run on the phase ``th = 2 pi u(t) / period``, where the time warp u starts
at rest (``u' = 0`` at t = 0) and reaches ``u' = 1`` with ``u'' = 0`` at ``t = ramp`` (a
smoothstep of the phase rate, so the reference accelerates from rest without a jump in
acceleration): ``u = t^3 / T^2 - t^4 / (2 T^3)`` below T = ramp, ``u = t - T / 2`` after; the
reference is periodic in t after the ramp. Before t = 0 it rests at ``r0``.
"""

from __future__ import annotations

import math

import numpy as np

from quadenv import _jit
from quadenv._jit import njit

TRAJECTORY_KINDS = ("course", "figure_eight", "helix", "random")
COURSE, FIGURE_EIGHT, HELIX, RANDOM = range(len(TRAJECTORY_KINDS))

# The packed parameters of a trajectory, by name and size, in this order; the names are the
# TrackTask fields they are copied from (pack_parameters).
TCONF_FIELDS = (
    ("jounce_b", 1),  # lobe length b [s]
    ("jounce_c", 1),  # coast c [s]
    ("max_speed", 1),  # plateau speed limit of a leg [m/s]; 0: every leg coasts c
    ("figure_eight_size", 2),  # half-widths (A, B) along x and y [m]
    ("helix_radius", 1),  # R [m]
    ("helix_climb", 1),  # climb per turn [m]
    ("period", 1),  # period of the periodic shapes [s]
    ("ramp", 1),  # time to reach the full phase rate from rest [s]
    ("duration", 1),  # duration of the periodic shapes [s]
)


def _offsets(fields) -> dict[str, int]:
    offsets, start = {}, 0
    for name, size in fields:
        offsets[name] = start
        start += size
    offsets["size"] = start
    return offsets


TCONF_OFFSETS = _offsets(TCONF_FIELDS)
TCONF_SIZE = TCONF_OFFSETS["size"]
T_B = TCONF_OFFSETS["jounce_b"]
T_C = TCONF_OFFSETS["jounce_c"]
T_MAX_SPEED = TCONF_OFFSETS["max_speed"]
T_EIGHT = TCONF_OFFSETS["figure_eight_size"]
T_RADIUS = TCONF_OFFSETS["helix_radius"]
T_CLIMB = TCONF_OFFSETS["helix_climb"]
T_PERIOD = TCONF_OFFSETS["period"]
T_RAMP = TCONF_OFFSETS["ramp"]
T_DURATION = TCONF_OFFSETS["duration"]


def pack_parameters(task, out=None, base: int = 0) -> np.ndarray:
    """Copy a TrackTask's trajectory parameters into ``out[base : base + TCONF_SIZE]`` (a new
    array of TCONF_SIZE when ``out`` is None); returns ``out``."""
    if out is None:
        out = np.zeros(base + TCONF_SIZE)
    for name, size in TCONF_FIELDS:
        value = np.asarray(getattr(task, name), dtype=np.float64).reshape(size)
        out[base + TCONF_OFFSETS[name] : base + TCONF_OFFSETS[name] + size] = value
    return out


def kind_index(kind: str) -> int:
    """The index of a kind name in :data:`TRAJECTORY_KINDS`."""
    if kind not in TRAJECTORY_KINDS:
        raise ValueError(f"trajectory must be one of {TRAJECTORY_KINDS}, got {kind!r}")
    return TRAJECTORY_KINDS.index(kind)


# The seven pieces of a profile of unit amplitude: sign of the jounce, lobe frequency times b,
# start time as start_b * b + start_c * c, length as len_b * b + len_c * c; the coast has sign 0.
_SIGN = (1.0, -1.0, 1.0, 0.0, -1.0, 1.0, -1.0)
_WB = (math.pi, 0.5 * math.pi, math.pi, math.pi, math.pi, 0.5 * math.pi, math.pi)
_START_B = (0.0, 1.0, 3.0, 4.0, 4.0, 5.0, 7.0)
_START_C = (0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
_LEN_B = (1.0, 2.0, 1.0, 0.0, 1.0, 2.0, 1.0)
_LEN_C = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
NUM_PIECES = len(_SIGN)


@njit(inline="always")
def piece(tau, amplitude, w, p0, v0, a0, j0):
    """Position ... jounce at time tau into a piece of jounce ``amplitude sin(w tau)`` that starts
    at position p0, velocity v0, acceleration a0, jerk j0 (scalars or, interpreted, arrays)."""
    s, c = np.sin(w * tau), np.cos(w * tau)
    k = amplitude / w
    jounce = amplitude * s
    jerk = j0 + k * (1.0 - c)
    acc = a0 + j0 * tau + k * (tau - s / w)
    vel = v0 + a0 * tau + 0.5 * j0 * tau**2 + k * (0.5 * tau**2 - (1.0 - c) / w**2)
    pos = (
        p0 + v0 * tau + 0.5 * a0 * tau**2 + j0 * tau**3 / 6.0 + k * (tau**3 / 6.0 - (tau - s / w) / w**2)
    )
    return pos, vel, acc, jerk, jounce


@njit(inline="always")
def unit_profile_at(t, b, c):
    """The profile of amplitude 1 at time t [s]: (position, velocity, acceleration, jerk, jounce).

    At rest at 0 before t = 0; at rest at its end, exactly (zero derivatives), from t = 8b + c.
    """
    p0 = v0 = a0 = j0 = 0.0
    if t < 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(NUM_PIECES):
        start = _START_B[i] * b + _START_C[i] * c
        length = _LEN_B[i] * b + _LEN_C[i] * c
        w = _WB[i] / b
        tau = t - start
        if tau < length:
            return piece(tau, _SIGN[i], w, p0, v0, a0, j0)
        p0, v0, a0, j0, _ = piece(length, _SIGN[i], w, p0, v0, a0, j0)
    return p0, 0.0, 0.0, 0.0, 0.0


@njit
def _unit_profile_batch(t, b, c, out):
    for i in range(t.shape[0]):
        values = unit_profile_at(t[i], b[i], c[i])
        for k in range(5):
            out[k, i] = values[k]


def unit_profile(t, b, c) -> np.ndarray:
    """The profile of amplitude a = 1 at times t: array (5, ...) of position, velocity,
    acceleration, jerk and jounce. t, b, c broadcast; before t = 0 the vehicle is at rest at 0."""
    t, b, c = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (t, b, c)))
    shape = t.shape
    flat = [np.ascontiguousarray(v).reshape(-1) for v in (t, b, c)]
    out = np.empty((5, flat[0].shape[0]))
    _unit_profile_batch(flat[0], flat[1], flat[2], out)
    return out.reshape((5, *shape))


@njit(inline="always")
def amplitude_for_distance(distance, b, c):
    """Jounce amplitude [m/s^4] that flies ``distance`` [m]: ``D pi^3 / (3 b^3 (pi^2 + 4)(4b + c))``."""
    return distance * math.pi**3 / (3.0 * b**3 * (math.pi**2 + 4.0) * (4.0 * b + c))


@njit(inline="always")
def leg_coast(distance, b, c, max_speed):
    """Coast of a leg of ``distance`` [m]: c, or at least ``D / max_speed - 4 b`` where
    ``max_speed > 0`` (so that the plateau speed ``D / (4 b + c)`` is at most max_speed)."""
    if max_speed > 0.0:
        return max(c, distance / max_speed - 4.0 * b)
    return c


@njit(inline="always")
def _leg_length(points, i):
    dx = points[i, 0] - points[i - 1, 0]
    dy = points[i, 1] - points[i - 1, 1]
    dz = points[i, 2] - points[i - 1, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(inline="always")
def course_duration(points, count, b, c, max_speed):
    """Time from the start of the first leg to rest at ``points[count - 1]`` [s]."""
    total = 0.0
    for i in range(1, count):
        total += 8.0 * b + leg_coast(_leg_length(points, i), b, c, max_speed)
    return total


@njit(inline="always")
def _course_state(t, points, count, b, c, max_speed):
    t_leg = t
    for i in range(1, count):
        length = _leg_length(points, i)
        coast = leg_coast(length, b, c, max_speed)
        leg_time = 8.0 * b + coast
        if t_leg < leg_time:
            if length > 0.0:
                a = amplitude_for_distance(length, b, coast)
                pos, vel, acc, _, _ = unit_profile_at(t_leg, b, coast)
                ux = (points[i, 0] - points[i - 1, 0]) / length
                uy = (points[i, 1] - points[i - 1, 1]) / length
                uz = (points[i, 2] - points[i - 1, 2]) / length
                p, v, ac = a * pos, a * vel, a * acc
                return (
                    points[i - 1, 0] + p * ux, points[i - 1, 1] + p * uy, points[i - 1, 2] + p * uz,
                    v * ux, v * uy, v * uz, ac * ux, ac * uy, ac * uz,
                )  # fmt: skip
            return (points[i - 1, 0], points[i - 1, 1], points[i - 1, 2],
                    0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # fmt: skip
        t_leg -= leg_time
    last = count - 1
    return points[last, 0], points[last, 1], points[last, 2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(inline="always")
def phase_warp(t, ramp):
    """The time warp u(t) of the periodic shapes and its first two derivatives (u, u', u'')."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= ramp:
        return t - 0.5 * ramp, 1.0, 0.0
    r2 = ramp * ramp
    r3 = r2 * ramp
    return (
        t**3 / r2 - t**4 / (2.0 * r3),
        3.0 * t * t / r2 - 2.0 * t**3 / r3,
        6.0 * t / r2 - 6.0 * t * t / r3,
    )


@njit(inline="always")
def _periodic_state(t, points, kind, tconf, base):
    u, u1, u2 = phase_warp(t, tconf[base + T_RAMP])
    w = 2.0 * math.pi / tconf[base + T_PERIOD]
    th, th1, th2 = w * u, w * u1, w * u2  # phase and its rates
    s1, c1 = math.sin(th), math.cos(th)
    if kind == FIGURE_EIGHT:
        ax, ay = tconf[base + T_EIGHT], tconf[base + T_EIGHT + 1]
        s2, c2 = math.sin(2.0 * th), math.cos(2.0 * th)
        # f(th), f'(th), f''(th) per axis; r' = f' th', r'' = f'' th'^2 + f' th''
        fx, dfx, ddfx = ax * s1, ax * c1, -ax * s1
        fy, dfy, ddfy = ay * s2, 2.0 * ay * c2, -4.0 * ay * s2
        fz = dfz = ddfz = 0.0
    else:
        radius, climb = tconf[base + T_RADIUS], tconf[base + T_CLIMB]
        fx, dfx, ddfx = radius * s1, radius * c1, -radius * s1
        fy, dfy, ddfy = radius * (1.0 - c1), radius * s1, radius * c1
        rise = climb / (2.0 * math.pi)
        fz, dfz, ddfz = rise * th, rise, 0.0
    q1 = th1 * th1
    return (
        points[0, 0] + fx, points[0, 1] + fy, points[0, 2] + fz,
        dfx * th1, dfy * th1, dfz * th1,
        ddfx * q1 + dfx * th2, ddfy * q1 + dfy * th2, ddfz * q1 + dfz * th2,
    )  # fmt: skip


@njit(inline="always")
def reference_state(t, points, count, kind, tconf, base):
    """The reference at time t [s]: (x, y, z, vx, vy, vz, ax, ay, az), inertial [m, m/s, m/s^2].

    points: (>= count, 3) float64, row 0 the start; kind: an index of TRAJECTORY_KINDS;
    tconf[base : base + TCONF_SIZE]: the parameters (TCONF_FIELDS). Allocates nothing.
    """
    if kind == FIGURE_EIGHT or kind == HELIX:
        return _periodic_state(t, points, kind, tconf, base)
    return _course_state(
        t, points, count, tconf[base + T_B], tconf[base + T_C], tconf[base + T_MAX_SPEED]
    )


@njit(inline="always")
def duration(points, count, kind, tconf, base):
    """The trajectory's duration [s]: the course's total time for the jounce kinds, the
    configured ``duration`` for the periodic ones."""
    if kind == FIGURE_EIGHT or kind == HELIX:
        return tconf[base + T_DURATION]
    return course_duration(
        points, count, tconf[base + T_B], tconf[base + T_C], tconf[base + T_MAX_SPEED]
    )


@njit
def _reference_batch(t, points, count, kind, tconf, base, out):
    for i in range(t.shape[0]):
        values = reference_state(t[i], points, count, kind, tconf, base)
        for k in range(9):
            out[i, k] = values[k]


def reference_states(t, points, kind, tconf, base: int = 0, count: int | None = None) -> np.ndarray:
    """:func:`reference_state` at many times t (any shape): array (..., 9), for Python callers
    (tests, plots, bounds). ``kind`` is an index or a name of TRAJECTORY_KINDS."""
    if isinstance(kind, str):
        kind = kind_index(kind)
    points = np.ascontiguousarray(points, dtype=np.float64)
    count = points.shape[0] if count is None else int(count)
    t = np.asarray(t, dtype=np.float64)
    flat = np.ascontiguousarray(t).reshape(-1)
    out = np.empty((flat.shape[0], 9))
    tconf = np.ascontiguousarray(tconf, dtype=np.float64)
    # the install-built copy where there is one (a fresh process then compiles nothing here)
    batch = _jit.aot_function("reference_batch") or _reference_batch
    batch(np.ascontiguousarray(flat), points, count, int(kind), tconf, int(base), out)
    return out.reshape((*t.shape, 9))
