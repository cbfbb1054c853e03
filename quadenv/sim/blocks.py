"""The compiled building blocks a task's functions call (inlined into the step with them).

Each is ``@njit(inline="always")`` and allocates nothing (the step's templates run without
numba's reference counting: docs/tasks.md). They read the packed arrays of
:mod:`quadenv.sim.rows` by their layouts' names.
"""

from __future__ import annotations

import math

from quadenv._jit import njit
from quadenv.sim.conventions import POS_START, RATES_START, VEL_START
from quadenv.sim.rotors import model_tuple
from quadenv.sim.rows import CONF, IROW, ROW


@njit(inline="always")
def nominal_params(fconf):
    """The nominal parameters in fconf, as a tuple in MODEL_FIELDS order."""
    return model_tuple(fconf, CONF.nominal)


@njit(inline="always")
def start_value(center, half, u):
    """A start state's component drawn uniformly about its centre: center + half (2 u - 1) for a
    uniform u in [0, 1) (the step's start draw)."""
    return center + half * (2.0 * u - 1.0)


@njit(inline="always")
def goal_point(goals, i, g):
    """Point g of env i's course, a 3-tuple."""
    return (goals[i, g, 0], goals[i, g, 1], goals[i, g, 2])


@njit(inline="always")
def distance_to(point, s):
    """Distance from the position of state s to a point [m]."""
    x, y, z = s[POS_START], s[POS_START + 1], s[POS_START + 2]
    ex, ey, ez = point[0] - x, point[1] - y, point[2] - z
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@njit(inline="always")
def hover_action_distance(a, fconf):
    """The squared distance of the action a (a 4-tuple) from the action that holds hover: what
    the effort terms of the tasks cost."""
    total = 0.0
    for j in range(4):
        d = a[j] - fconf[CONF.action_hover + j]
        total += d * d
    return total


@njit(inline="always")
def observe_body(obs, i, n, s, R):
    """The entries every task's observation ends with, from obs[i, n] on: velocity (3), R_IB
    row-major (9), body rates (3). Returns the index after them."""
    for j in range(3):
        obs[i, n + j] = s[VEL_START + j]
    for j in range(9):
        obs[i, n + 3 + j] = R[j]
    for j in range(3):
        obs[i, n + 12 + j] = s[RATES_START + j]
    return n + 15


BODY_SIZE = 15  # entries observe_body writes
IMU_SIZE = 7  # entries observe_imu writes


@njit(inline="always")
def observe_imu(obs, i, n, s, q):
    """The IMU-like replacement of :func:`observe_body`'s entries, from obs[i, n] on: the
    attitude as the unit quaternion q of R_IB (4, ``q_w >= 0``:
    :func:`quadenv.sim.dynamics.quaternion_from_rotation`) and the body rates of s (3); no
    velocity. Returns the index after them."""
    for j in range(4):
        obs[i, n + j] = q[j]
    for j in range(3):
        obs[i, n + 4 + j] = s[RATES_START + j]
    return n + IMU_SIZE


@njit(inline="always")
def fixed_course(i, fbuf, ibuf, goals, fconf, draws, course_at, count):
    """Env i's episode data of the fixed course: its points (fconf from ``course_at``, ``count``
    of them) and the flight volume (a task's ``course`` where nothing is drawn)."""
    for j in range(3):
        fbuf[i, ROW.lo + j] = fconf[CONF.lo + j]
        fbuf[i, ROW.hi + j] = fconf[CONF.hi + j]
    for g in range(count):
        for j in range(3):
            goals[i, g, j] = fconf[course_at + 3 * g + j]
    ibuf[i, IROW.count] = count
