"""The jounce trajectory of Section 5.1 (Eq. 28 with the corrected middle piece, E9).

Checked against the equation itself (the jounce pieces as printed, with E9), calculus (each
derivative is the difference quotient of the one before; no jumps at the piece boundaries) and the
closed forms derived from them (peak jerk, peak acceleration, plateau velocity, leg length).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadenv.baselines.trajectory import (
    JounceLeg,
    JounceProfile,
    leg_amplitude,
    leg_reference,
    unit_profile,
)

CASES = [(1.0, 0.5, 2.0), (2.5, 0.3, 0.0), (-0.7, 1.2, 0.4)]


def eq28_jounce(t, a, b, c):
    """Eq. 28 with E9, the accelerating block, then the coast and the negated block."""
    t = np.asarray(t, dtype=np.float64)

    def block(u):
        return np.select(
            [(u >= 0) & (u < b), (u >= b) & (u < 3 * b), (u >= 3 * b) & (u < 4 * b)],
            [
                a * np.sin(np.pi * u / b),
                -a * np.sin(np.pi * (u - b) / (2 * b)),
                a * np.sin(np.pi * u / b - 3 * np.pi),
            ],
            0.0,
        )

    return block(t) - block(t - 4 * b - c)


@pytest.mark.parametrize(("a", "b", "c"), CASES)
def test_jounce_is_eq28_with_e9(a, b, c):
    p = JounceProfile(a, b, c)
    t = np.linspace(-0.5, p.duration + 0.5, 4001)
    np.testing.assert_allclose(p.sample(t).jounce, eq28_jounce(t, a, b, c), atol=1e-12 * abs(a))


@pytest.mark.parametrize(("a", "b", "c"), CASES)
def test_each_derivative_is_the_derivative_of_the_one_before(a, b, c):
    p = JounceProfile(a, b, c)
    t = np.linspace(-0.2, p.duration + 0.2, 20001)
    h = 1e-6
    hi, lo = p.sample(t + h), p.sample(t - h)
    for integral, derivative in (("position", "velocity"), ("velocity", "acceleration"),
                                 ("acceleration", "jerk"), ("jerk", "jounce")):  # fmt: skip
        numeric = (getattr(hi, integral) - getattr(lo, integral)) / (2 * h)
        scale = np.abs(getattr(p.sample(t), derivative)).max()
        # jounce has kinks at the piece boundaries, where the central difference averages
        np.testing.assert_allclose(numeric, getattr(p.sample(t), derivative), atol=2e-4 * scale)


@pytest.mark.parametrize(("a", "b", "c"), CASES)
def test_no_jump_at_any_piece_boundary(a, b, c):
    # The printed middle pieces (E9) leave a jump in jerk or acceleration; the corrected one none.
    p = JounceProfile(a, b, c)
    boundaries = np.array([0, b, 3 * b, 4 * b, 4 * b + c, 5 * b + c, 7 * b + c, 8 * b + c])
    eps = 1e-9
    before, after = p.sample(boundaries - eps), p.sample(boundaries + eps)
    for name in ("position", "velocity", "acceleration", "jerk", "jounce"):
        np.testing.assert_allclose(
            getattr(before, name), getattr(after, name), atol=1e-7 * max(1, abs(a))
        )


def test_printed_middle_piece_would_leave_a_jerk_jump():
    # E9: with -a sin(pi t / b - pi) on [b, 3b] the jerk after the block is not back to zero.
    a, b = 1.0, 0.5
    t = np.linspace(0, 4 * b, 400001)
    middle = -a * np.sin(np.pi * t / b - np.pi)
    printed = np.where(
        t < b,
        a * np.sin(np.pi * t / b),
        np.where(t < 3 * b, middle, a * np.sin(np.pi * t / b - 3 * np.pi)),
    )
    jerk_end = np.trapezoid(printed, t)
    assert abs(jerk_end) > 0.1
    assert JounceProfile(a, b).sample(4 * b).jerk == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("a", "b", "c"), CASES)
def test_closed_forms(a, b, c):
    p = JounceProfile(a, b, c)
    t = np.linspace(0, p.duration, 200001)
    s = p.sample(t)
    assert np.abs(s.jerk).max() == pytest.approx(2 * abs(a) * b / math.pi, rel=1e-9)
    assert p.sample(b).jerk == pytest.approx(2 * a * b / math.pi, rel=1e-12)
    assert np.abs(s.acceleration).max() == pytest.approx(
        abs(a) * b**2 * (math.pi + 4) / math.pi**2, rel=1e-8
    )
    assert p.sample(2 * b).acceleration == pytest.approx(
        a * b**2 * (math.pi + 4) / math.pi**2, rel=1e-12
    )
    plateau = 3 * a * b**3 * (math.pi**2 + 4) / math.pi**3
    coast = (t >= 4 * b) & (t <= 4 * b + c)
    np.testing.assert_allclose(p.sample(4 * b).velocity, plateau, rtol=1e-12)
    if c > 0:
        np.testing.assert_allclose(s.velocity[coast], plateau, rtol=1e-12)
        np.testing.assert_allclose(s.acceleration[coast], 0.0, atol=1e-12)
    assert p.plateau_velocity == pytest.approx(plateau, rel=1e-14)
    assert p.distance == pytest.approx(plateau * (4 * b + c), rel=1e-14)
    assert p.sample(p.duration).position == pytest.approx(p.distance, rel=1e-12)


@pytest.mark.parametrize(("a", "b", "c"), CASES)
def test_rest_to_rest_and_mirror_image(a, b, c):
    p = JounceProfile(a, b, c)
    before = p.sample(np.array([-1.0, -1e-3, 0.0]))
    for name in ("position", "velocity", "acceleration", "jerk", "jounce"):
        np.testing.assert_allclose(getattr(before, name), 0.0, atol=1e-15)
    after = p.sample(p.duration + np.array([0.0, 0.5, 10.0]))
    np.testing.assert_allclose(after.position, p.distance, rtol=1e-12)
    for name in ("velocity", "acceleration", "jerk", "jounce"):
        np.testing.assert_allclose(getattr(after, name), 0.0, atol=1e-12 * max(1, abs(a)))
    # The decelerating block mirrors the accelerating one.
    u = np.linspace(0, 4 * b, 101)
    np.testing.assert_allclose(p.sample(u + 4 * b + c).jounce, -p.sample(u).jounce, atol=1e-12)
    np.testing.assert_allclose(
        p.sample(u + 4 * b + c).acceleration, -p.sample(u).acceleration, atol=1e-12
    )


def test_paper_example_values():
    p = JounceProfile(a=1.0, b=0.5, c=2.0)
    assert p.distance == pytest.approx(0.671, abs=5e-4)
    assert p.duration == pytest.approx(6.0)
    assert p.peak_jerk == pytest.approx(1 / math.pi)
    assert p.peak_acceleration == pytest.approx(0.1809, abs=1e-4)
    assert p.plateau_velocity == pytest.approx(0.1677, abs=1e-4)


@pytest.mark.parametrize(
    ("distance", "b", "c"), [(0.671, 0.5, 2.0), (1.5, 0.4, 0.0), (3.0, 0.3, 1.7), (-2.0, 1.0, 0.5)]
)
def test_amplitude_design(distance, b, c):
    p = JounceProfile.for_distance(distance, b, c)
    assert p.sample(p.duration).position == pytest.approx(distance, rel=1e-12)
    assert p.a == pytest.approx(distance * math.pi**3 / (3 * b**3 * (math.pi**2 + 4) * (4 * b + c)))
    assert leg_amplitude(distance, b, c) == pytest.approx(p.a, rel=1e-14)
    assert JounceProfile.for_distance(0.671, 0.5, 2.0).a == pytest.approx(1.0, abs=2e-3)


def test_leg_along_a_3d_direction():
    start, end = np.array([0.5, -1.0, 2.0]), np.array([-1.0, 1.0, 3.0])
    leg = JounceLeg(tuple(start), tuple(end), b=0.4, c=0.3, t_start=1.5)
    u = (end - start) / np.linalg.norm(end - start)
    assert leg.length == pytest.approx(np.linalg.norm(end - start))
    t = np.linspace(0, leg.t_end + 1, 2001)
    s = leg.sample(t)
    # Every point and every derivative lies on the line through start and end.
    along = (s.position - start) @ u
    np.testing.assert_allclose(s.position, start + along[:, None] * u, atol=1e-12)
    for name in ("velocity", "acceleration", "jerk", "jounce"):
        v = getattr(s, name)
        np.testing.assert_allclose(v, (v @ u)[:, None] * u, atol=1e-12)
    one_d = leg.profile.sample(t - 1.5)
    np.testing.assert_allclose(along, one_d.position, atol=1e-12)
    np.testing.assert_allclose(s.position[t <= 1.5], np.broadcast_to(start, s.position[t <= 1.5].shape))
    np.testing.assert_allclose(leg.sample(leg.t_end).position, end, atol=1e-12)


def test_zero_length_leg_holds():
    leg = JounceLeg((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), b=0.5)
    s = leg.sample(np.linspace(0, 5, 11))
    np.testing.assert_allclose(s.position, np.tile([1.0, 2.0, 3.0], (11, 1)))
    np.testing.assert_allclose(s.velocity, 0.0)


def test_batched_legs_match_single_legs():
    rng = np.random.default_rng(3)
    starts, ends = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    t = rng.uniform(0, 5, 5)
    c = rng.uniform(0, 1, 5)
    batch = leg_reference(starts, ends, t, 0.45, c)
    for i in range(5):
        single = JounceLeg(tuple(starts[i]), tuple(ends[i]), 0.45, c[i]).sample(t[i])
        for name in ("position", "velocity", "acceleration", "jerk", "jounce"):
            np.testing.assert_allclose(getattr(batch, name)[i], getattr(single, name), atol=1e-13)


def test_unit_profile_broadcasts():
    out = unit_profile(np.zeros((2, 3)), 0.5, np.ones(3))
    assert out.shape == (5, 2, 3)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"a": 1.0, "b": 0.0}, "b"), ({"a": 1.0, "b": -1.0}, "b"), ({"a": 1.0, "b": 0.5, "c": -0.1}, "c"),
     ({"a": float("nan"), "b": 0.5}, "a")],
)  # fmt: skip
def test_bad_profile_arguments_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        JounceProfile(**kwargs)


def test_bad_leg_arguments_raise():
    with pytest.raises(ValueError, match="start"):
        JounceLeg((0.0, 0.0), (1.0, 0.0, 0.0), b=0.5)
    with pytest.raises(ValueError, match="b"):
        JounceLeg((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), b=0.0)
    with pytest.raises(ValueError, match="distance"):
        JounceProfile.for_distance(float("inf"), 0.5)
