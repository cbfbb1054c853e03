"""Random checkpoint courses, drawn in compiled code from a generator's state (:mod:`quadenv.sim.pcg64`).

:func:`random_course` is the one implementation: the env kernel calls it on an env's row of
generator states at an autoreset, and :func:`draw_course` runs it for a ``numpy`` Generator (the
course of ``CheckpointTask(layout="random")``), so that both give the same course from the same
state, bit for bit, and leave the same state behind.

A course of ``k`` legs takes ``3 k`` consecutive doubles of the generator (the numbers of one
``Generator.random(3 * k)``): per leg its heading (the first uniform in [-pi, pi), each later one a
turn uniform in [-pi/2, pi/2)), its length uniform in ``[leg_lo, leg_hi)`` and its climb uniform in
``[-max_climb, max_climb)``.
"""

from __future__ import annotations

import math

import numpy as np

from quadenv._jit import njit
from quadenv.sim import pcg64
from quadenv.sim.layout import Layout


@njit(inline="always")
def _python_square(v):
    """``v ** 2`` as Python computes it for a float: libm's ``pow(v, 2.0)``, which is not always
    the correctly rounded ``v * v`` (one ulp off for about 0.1 % of values with glibc 2.36).
    LLVM folds ``pow(v, 2.0)`` into ``v * v``; an exponent it cannot prove to be 2 keeps the call
    (``0.0 * v`` is 0 for any finite v)."""
    return math.pow(v, 2.0 + 0.0 * v)


@njit(inline="always")
def random_course(rows, i, points, k, x0, y0, z0, leg_lo, leg_hi, max_climb):
    """Draw a course of ``k`` checkpoints [m] from the start ``(x0, y0, z0)`` into
    ``points[0:k, 0:3]`` (a float64 array of at least that shape, such as an env's row of the
    kernel's goals), from the generator in ``rows[i]`` (:mod:`quadenv.sim.pcg64`), whose state it
    advances by ``3 k`` doubles."""
    x, y, z = x0, y0, z0
    heading = 0.0
    for j in range(k):
        u = pcg64.next_double(rows, i)
        if j == 0:
            heading = -math.pi + (math.pi - -math.pi) * u
        else:
            heading += -math.pi / 2 + (math.pi / 2 - -math.pi / 2) * u
        length = leg_lo + (leg_hi - leg_lo) * pcg64.next_double(rows, i)
        climb = -max_climb + (max_climb - -max_climb) * pcg64.next_double(rows, i)
        horizontal = np.sqrt(max(_python_square(length) - _python_square(climb), 0.0))
        x, y, z = x + horizontal * math.cos(heading), y + horizontal * math.sin(heading), z + climb
        points[j, 0], points[j, 1], points[j, 2] = x, y, z


def draw_course(
    rng: np.random.Generator,
    k: int,
    start: tuple[float, float, float],
    leg_length: tuple[float, float],
    max_climb: float,
) -> np.ndarray:
    """A course (k, 3) [m] of ``k`` legs from ``start``, each leg's length in ``leg_length``
    (min, max) [m] and its climb within +-``max_climb`` [m], drawn from ``rng`` (a PCG64
    generator, which goes on after the course's ``3 k`` doubles) by :func:`random_course`."""
    rows = np.empty((1, pcg64.ROW), dtype=np.uint64)
    pcg64.load(rng, rows, 0)
    points = np.empty((k, 3))
    x0, y0, z0 = (float(v) for v in start)
    lo, hi = (float(v) for v in leg_length)
    with np.errstate(**pcg64.WRAP):  # interpreted, numpy would warn of the wrap-around
        random_course(rows, 0, points, int(k), x0, y0, z0, lo, hi, float(max_climb))
    pcg64.store(rows, 0, rng)
    return points


# The configuration a task's kernel draws a random course from, in its fconf (a task's config
# layout includes these fields; course_config gives their values).
COURSE_FIELDS = (
    ("random", 1, "1.0: the kernel draws each episode's course, else 0.0 (a fixed course)"),
    ("legs", 1, "legs of a random course"),
    ("leg_length", 2, "its legs' shortest and longest length [m]"),
    ("max_climb", 1, "their largest climb [m]"),
    ("start_position", 3, "where the course starts [m]"),
    ("margin", 1, "the flight volume: the course's bounding box, start included, grown by this [m]"),
)
COURSE_LAYOUT = Layout("fconf", COURSE_FIELDS)
COURSE = COURSE_LAYOUT.at  # offsets from where a task puts the fields
COURSE_SIZE = COURSE_LAYOUT.size


def course_config(random: bool, legs: int, leg_length, max_climb: float, start, margin: float) -> list:
    """The values of COURSE_FIELDS, in order."""
    return [float(random), legs, *leg_length, max_climb, *start, margin]


@njit(inline="always")
def draw_into(i, fbuf, ibuf, goals, fconf, draws, at, first, lo_at, hi_at, count_at):
    """Env i's random course in its kernel rows: ``fconf[at:]`` holds COURSE_FIELDS; the
    checkpoints go to ``goals[i, first:]`` (rows before ``first`` are the task's), the points'
    count (``first`` plus the legs) to ``ibuf[i, count_at]``, and the flight volume, the bounding
    box of start and checkpoints grown by the margin, to ``fbuf[i, lo_at:]`` and ``fbuf[i, hi_at:]``
    (what the tasks' ``bounds`` compute in Python)."""
    k = int(fconf[at + COURSE.legs])
    p = at + COURSE.start_position
    legs = at + COURSE.leg_length
    x0, y0, z0 = fconf[p], fconf[p + 1], fconf[p + 2]
    leg_lo, leg_hi, max_climb = fconf[legs], fconf[legs + 1], fconf[at + COURSE.max_climb]
    random_course(draws, i, goals[i, first:], k, x0, y0, z0, leg_lo, leg_hi, max_climb)
    margin = fconf[at + COURSE.margin]
    for j in range(3):
        lo = hi = fconf[p + j]
        for g in range(first, first + k):
            lo = min(lo, goals[i, g, j])
            hi = max(hi, goals[i, g, j])
        fbuf[i, lo_at + j] = lo - margin
        fbuf[i, hi_at + j] = hi + margin
    ibuf[i, count_at] = first + k
