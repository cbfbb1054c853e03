"""The paper's Section 3 open-loop flight against what the paper reports (text, Figures 2-4 and
errata E3, E11), flown as the paper flies it: explicit Euler at 0.1 ms.

Tolerances are what a reading of the figures supports: the text rounds ("approx. 25 degrees",
"approximately 22 degrees"), the figures resolve about half a degree and a few millimetres. Each
band is narrow enough that a wrong rotor sign, a wrong yaw sign (E2) or a missing coupling term
fails it:

* climb in the first 0.5 s: 0.083 m read off Figure 3 (E11; the text's 0.1 m is wrong),
  +-0.005 m; the pure sine of 10 % of hover 0.074 m +-0.003 m;
* phi after the roll manoeuvre (t = 1.0 s): 25 deg +-1.5 deg;
* theta after the pitch manoeuvre (t = 1.5 s): 22 deg +-1.5 deg;
* psi during the pitch manoeuvre: +10.6 deg +-1 deg; during the yaw manoeuvre: -4.5 deg +-1 deg
  (E3; the text's "psi increases about 10 degrees" belongs to the pitch manoeuvre);
* afterwards the vehicle accelerates towards -y and +x and sinks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadenv.baselines.open_loop import figure2_climb_schedule, section3_rotor_speeds, simulate_section3
from quadenv.sim.params import QuadParams

H = QuadParams().hover_omega
A = 0.05 * H
DT = 1e-4


@pytest.fixture(scope="module")
def flight():
    t, states, omegas = simulate_section3()
    return t, states, omegas


def at(flight, time):
    t, states, _ = flight
    i = round(time / DT)
    assert t[i] == pytest.approx(time)
    return states[i]


def deg(x):
    return math.degrees(x)


def test_schedule_segments():
    # Sample each segment at its quarter period, where sin(4 pi t') = 1.
    np.testing.assert_allclose(section3_rotor_speeds(0.625), [H, H - A, H, H + A], rtol=1e-12)
    np.testing.assert_allclose(section3_rotor_speeds(1.125), [H - A, H, H + A, H], rtol=1e-12)
    np.testing.assert_allclose(section3_rotor_speeds(1.625), [H + A, H - A, H + A, H - A], rtol=1e-12)
    np.testing.assert_allclose(section3_rotor_speeds(0.125, climb="sine"), [1.1 * H] * 4, rtol=1e-12)
    # And three quarters in, the opposite.
    np.testing.assert_allclose(section3_rotor_speeds(0.875), [H, H + A, H, H - A], rtol=1e-12)
    for t in (-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0):
        np.testing.assert_allclose(section3_rotor_speeds(t), [H] * 4, rtol=1e-12)
    assert A == pytest.approx(31.0, abs=0.05)


def test_schedule_is_vectorised_and_continuous():
    t = np.linspace(-0.1, 2.1, 2201)
    w = section3_rotor_speeds(t)
    assert w.shape == (2201, 4)
    np.testing.assert_array_equal(w[1000], section3_rotor_speeds(t[1000]))
    assert np.abs(np.diff(w, axis=0)).max() < 2.0  # rad/s per ms: no jumps
    assert section3_rotor_speeds(t.reshape(1, -1, 1)).shape == (1, 2201, 1, 4)


def test_figure_climb_schedule():
    t, delta = figure2_climb_schedule()
    assert t[0] == 0.0 and t[-1] == 0.5 and len(t) == 51
    assert delta[0] == delta[-1] == 0.0
    # Skewed as the figure is: peak near 0.105 s, trough near 0.393 s, about 10 % of hover.
    assert 0.09 <= t[np.argmax(delta)] <= 0.12 and 0.38 <= t[np.argmin(delta)] <= 0.41
    assert 0.09 < delta.max() / H < 0.11 and 0.09 < -delta.min() / H < 0.11
    w = section3_rotor_speeds(0.105)
    assert w[0] == pytest.approx(H + 63.7, abs=1e-9)


def test_schedule_scales_with_hover_speed():
    heavy = QuadParams(m=0.6)
    ratio = heavy.hover_omega / H
    for climb in ("figure", "sine"):
        np.testing.assert_allclose(
            section3_rotor_speeds([0.1, 0.7, 1.3], heavy, climb),
            section3_rotor_speeds([0.1, 0.7, 1.3], climb=climb) * ratio,
            rtol=1e-12,
        )


def test_bad_arguments():
    with pytest.raises(ValueError, match="climb"):
        section3_rotor_speeds(0.1, climb="cosine")
    with pytest.raises(ValueError, match=r"\bt\b"):
        section3_rotor_speeds(np.nan)
    with pytest.raises(ValueError, match="dt"):
        simulate_section3(dt=0.0)
    with pytest.raises(ValueError, match="dt"):
        simulate_section3(dt=0.3)
    with pytest.raises(ValueError, match="method"):
        simulate_section3(dt=0.5, method="midpoint")


def test_output_shapes(flight):
    t, states, omegas = flight
    assert t.shape == (20001,) and states.shape == (20001, 12) and omegas.shape == (20001, 4)
    assert t[-1] == pytest.approx(2.0)
    np.testing.assert_array_equal(states[0], 0.0)
    np.testing.assert_allclose(omegas, section3_rotor_speeds(t), rtol=1e-15)


def test_climb(flight):
    z = at(flight, 0.5)[2]
    assert z == pytest.approx(0.083, abs=0.005)
    np.testing.assert_allclose(at(flight, 0.5)[[0, 1, 3, 4, 5]], 0.0, atol=1e-12)  # straight up
    t, states, _ = simulate_section3(climb="sine")
    assert states[round(0.5 / DT), 2] == pytest.approx(0.074, abs=0.003)


def test_roll(flight):
    s = at(flight, 1.0)
    assert deg(s[3]) == pytest.approx(25.0, abs=1.5)
    assert abs(s[9]) < 0.05  # the manoeuvre stops the roll rate
    assert s[7] < -0.5  # accelerating towards -y
    assert abs(deg(s[4])) < 0.5 and abs(deg(s[5])) < 0.5


def test_pitch(flight):
    before, after = at(flight, 1.0), at(flight, 1.5)
    assert deg(after[4]) == pytest.approx(22.0, abs=1.5)
    assert deg(after[5] - before[5]) == pytest.approx(10.6, abs=1.0)  # E3
    assert after[6] > 0.5  # accelerating towards +x


def test_yaw(flight):
    before, after = at(flight, 1.5), at(flight, 2.0)
    assert deg(after[5] - before[5]) == pytest.approx(-4.5, abs=1.0)  # E3


def test_drift_and_sink(flight):
    t, states, _ = flight
    end = states[-1]
    assert end[0] > 0.5 and end[6] > 0.0  # +x
    assert end[1] < -1.0 and end[7] < 0.0  # -y
    assert end[2] < at(flight, 1.5)[2] < at(flight, 1.0)[2] and end[8] < -0.5  # sinking
    # The total thrust stays close to hover (within 1 % on average over the flight).
    omegas = flight[2]
    thrust_ratio = np.mean(omegas**2, axis=1) / H**2
    assert abs(thrust_ratio.mean() - 1.0) < 0.01


def test_rk4_at_1_ms_matches_to_plotting_accuracy(flight):
    _, coarse, _ = simulate_section3(dt=1e-3, method="rk4")
    _, fine, _ = flight
    diff = np.abs(coarse - fine[::10])
    assert diff[:, 0:3].max() < 3e-3  # m
    assert np.degrees(diff[:, 3:6].max()) < 0.1
