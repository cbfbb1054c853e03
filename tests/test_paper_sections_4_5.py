"""The paper's Sections 4 and 5 on the model, against the numbers it reports.

* Section 4 (Figures 5-7): from xi = (0, 0, 1) m, eta = (10, 10, 10) degrees, z_d = 0 and Table 2,
  the altitude and the angles settle near zero by about 5 s, while x drifts over 1 m and y about
  -0.5 m ("moved over 1 meters in the direction of the positive x axis and 0,5 meters in the
  direction of the negative y axis").
* Section 5.1 (Figures 10-13; a = 1, b = 0.5, c = 2): the planned profile's closed forms, leg
  length 0.671 m; the feed-forward, flown open loop, takes x there with y and z at zero, and
  omega_1, omega_3 stay within about 1 rad/s of hover.
* Section 5.2 (Figures 15-17): with the printed phi and Table 3, x and z follow the profile, x
  peaking near 0.71 m around 6.3 s (Figure 16); with the corrected phi and Table 3, y diverges
  (E12); with the shipped gains all three follow.
* The checkpoint flight (Figure 14) with the tracker, on the model: observations built from the
  state as the env's contract lays them out, constant wind and random gusts as external force.

The controllers run at the env's 100 Hz here (the reproduction uses 1 ms; the numbers agree to
a few millimetres, docs/paper-reproduction.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadenv.baselines.controllers import SHIPPED, TABLE3
from quadenv.baselines.policies import CheckpointTrackerPolicy
from quadenv.baselines.reproduce import (
    PROFILE,
    numbers_section5_1,
    simulate_section4,
    simulate_section5_1,
    simulate_section5_2,
)
from quadenv.sim.dynamics import rotation_matrix, step
from quadenv.sim.params import QuadParams
from quadenv.tasks.checkpoint import CheckpointTask

P = QuadParams()
DT = 0.01


# Section 4 ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def section4():
    return simulate_section4(duration=10.0, dt=DT)


def test_section4_altitude_and_angles_settle_by_5s(section4):
    after = section4.t >= 5.0
    assert np.abs(section4.states[after, 2]).max() < 0.07  # from 1 m
    assert np.degrees(np.abs(section4.states[after, 3:6])).max() < 0.2  # from 10 degrees
    early = section4.t <= 1.0
    assert np.abs(section4.states[early, 2]).max() > 0.9  # it did start at 1 m


def test_section4_x_and_y_drift(section4):
    x, y = section4.states[:, 0], section4.states[:, 1]
    assert x[section4.t >= 5.0].min() > 1.0  # "over 1 meters" in +x
    assert -0.6 < y[-1] < -0.4  # "0,5 meters in the direction of the negative y axis"
    assert abs(section4.states[-1, 0] - section4.states[np.searchsorted(section4.t, 8.0), 0]) < 0.1


# Section 5.1 ----------------------------------------------------------------------------------
def test_section5_1_planned_profile():
    a, b, c = 1.0, 0.5, 2.0
    assert (PROFILE.a, PROFILE.b, PROFILE.c) == (a, b, c)
    numbers = numbers_section5_1(simulate_section5_1(dt=DT))
    assert numbers["peak_jerk_m_s3"]["sampled"] == pytest.approx(2 * a * b / math.pi, rel=1e-6)
    assert numbers["peak_acceleration_m_s2"]["sampled"] == pytest.approx(
        a * b**2 * (math.pi + 4) / math.pi**2, rel=1e-6
    )
    assert numbers["plateau_velocity_m_s"]["sampled"] == pytest.approx(
        3 * a * b**3 * (math.pi**2 + 4) / math.pi**3, rel=1e-9
    )
    assert numbers["leg_length_m"]["sampled"] == pytest.approx(0.671, abs=5e-4)


@pytest.fixture(scope="module")
def section5_1():
    return simulate_section5_1(duration=7.0, dt=1e-3)


def test_section5_1_feedforward_flies_the_leg_open_loop(section5_1):
    s = section5_1.states
    assert s[-1, 0] == pytest.approx(0.671, abs=2e-3)
    np.testing.assert_allclose(s[:, 0], section5_1.reference[:, 0], atol=2e-3)
    assert np.abs(s[:, 1]).max() < 1e-4 and np.abs(s[:, 2]).max() < 1e-4
    assert np.abs(s[:, 3]).max() < 1e-4  # no roll
    # theta takes the shape of the acceleration plus the drag compensation while coasting
    coast = (section5_1.t > 2.2) & (section5_1.t < 3.8)
    drag_tilt = math.atan(P.Ax * PROFILE.plateau_velocity / (P.m * P.g))
    np.testing.assert_allclose(s[coast, 4], drag_tilt, rtol=0.02)


def test_section5_1_rotor_speeds_stay_near_hover(section5_1):
    h = P.hover_omega
    deviation13 = np.abs(section5_1.omega[:, [0, 2]] - h).max()
    assert 0.1 < deviation13 < 1.0  # within about 1 rad/s, and not trivially zero
    # omega_3 - omega_1 (the pitch torque, I_yy theta'') takes the shape of the jounce: with
    # theta ~ (x'' + A_x x' / m) / g, theta'' ~ (jounce + A_x jerk / m) / g (sampled mid-interval)
    difference = section5_1.omega[:, 2] - section5_1.omega[:, 0]
    sample = PROFILE.sample(section5_1.t + 0.5e-3)
    shape = sample.jounce + P.Ax / P.m * sample.jerk
    assert np.corrcoef(difference, shape)[0, 1] > 0.999
    coast = (section5_1.t > 2.0) & (section5_1.t < 4.0)
    assert np.abs(difference[coast]).max() < 1e-3 * np.abs(difference).max()
    # omega_2 and omega_4 only carry the thrust: equal to each other throughout
    assert np.abs(section5_1.omega[:, 1] - section5_1.omega[:, 3]).max() < 1e-9


# Section 5.2 ----------------------------------------------------------------------------------
def test_section5_2_paper_phi_table3_follows_and_peaks_like_figure16():
    f = simulate_section5_2(TABLE3, "paper", dt=DT)
    assert f.t[-1] == pytest.approx(14.0)
    i = int(np.argmax(f.states[:, 0]))
    assert f.states[i, 0] == pytest.approx(0.71, abs=0.015)
    assert f.t[i] == pytest.approx(6.3, abs=0.25)
    error = np.abs(f.states[:, 0:3] - f.reference)
    assert error[:, 0].max() < 0.1 and error[:, 2].max() < 0.1  # x and z follow
    late = f.t >= 12.0
    assert error[late].max() < 0.05  # and settle at the end of the leg


def test_section5_2_corrected_phi_table3_y_diverges():
    f = simulate_section5_2(TABLE3, "corrected", dt=DT)
    error = np.abs(f.states[:, 0:3] - f.reference)
    # y goes first: it oscillates with growing amplitude while x and z still follow
    grows = f.t <= 10.0
    assert error[grows, 1].max() > 1.0
    assert error[f.t <= 7.0, 1].max() > 3 * error[f.t <= 7.0, 0].max()
    assert f.t[-1] < 14.0  # the flight was stopped: it left 20 m around the reference


def test_section5_2_shipped_gains_follow_on_all_three_axes():
    f = simulate_section5_2(SHIPPED, "corrected", dt=DT)
    assert f.t[-1] == pytest.approx(14.0)
    error = np.abs(f.states[:, 0:3] - f.reference)
    assert error.max() < 0.05
    assert error[f.t >= 8.0].max() < 1e-3


# The checkpoint flight on the model -------------------------------------------------------------
LAYOUT = {"checkpoint_error": slice(0, 3), "next_checkpoint_error": slice(3, 6),
          "checkpoint_progress": slice(6, 7), "velocity": slice(7, 10), "rotation": slice(10, 19),
          "rates": slice(19, 22)}  # fmt: skip
COURSE = np.array([(1.5, 0.0, 1.0), (3.0, 0.0, 1.0), (3.0, 1.5, 1.0), (3.0, 3.0, 1.0)])


def observe(state, course, index):
    obs = np.zeros(22)
    obs[LAYOUT["checkpoint_error"]] = course[index] - state[0:3]
    obs[LAYOUT["next_checkpoint_error"]] = course[min(index + 1, len(course) - 1)] - state[0:3]
    obs[LAYOUT["checkpoint_progress"]] = index / len(course)
    obs[LAYOUT["velocity"]] = state[6:9]
    obs[LAYOUT["rotation"]] = rotation_matrix(state[3:6]).reshape(9)
    obs[LAYOUT["rates"]] = state[9:12]
    return obs.astype(np.float32)


def fly_course(wind=(0.0, 0.0, 0.0), gust_std=0.0, seed=0, duration=20.0, radius=0.2):
    """Returns the time at which the last checkpoint was reached (None if not) and the path."""
    policy = CheckpointTrackerPolicy(
        params=P,
        action_mode="rotor_speeds",
        dt=DT,
        observation_layout=LAYOUT,
        evaluation=CheckpointTask.evaluation,
    )
    rng = np.random.default_rng(seed)
    state = np.zeros(12)
    state[2] = 1.0
    index = 0
    gust = np.zeros(3)
    path = []
    for k in range(round(duration / DT)):
        action, _ = policy.predict(observe(state, COURSE, index))
        omega = P.omega_min + (action.astype(np.float64) + 1.0) / 2.0 * (P.omega_max - P.omega_min)
        gust = 0.9 * gust + gust_std * math.sqrt(1 - 0.81) * rng.standard_normal(3)
        state = step(state, omega, DT, P, force=np.asarray(wind) + gust)
        path.append(state[0:3].copy())
        if np.linalg.norm(COURSE[index] - state[0:3]) < radius:
            index += 1
            if index == len(COURSE):
                return (k + 1) * DT, np.array(path)
    return None, np.array(path)


def test_checkpoint_tracker_flies_the_course_on_the_model():
    done, path = fly_course()
    assert done is not None and done < 15.0
    # it flies the legs: never far from the L-shaped polyline through start and checkpoints
    assert np.abs(path[:, 2] - 1.0).max() < 0.05
    assert path[:, 0].max() < 3.3 and path[:, 1].min() > -0.3


def test_checkpoint_tracker_flies_the_course_in_wind_and_gusts():
    done, _ = fly_course(wind=(0.15, -0.1, 0.0), gust_std=0.1, seed=1)
    assert done is not None and done < 18.0


# The reproduction command ----------------------------------------------------------------------
def test_reproduce_names_the_missing_plot_extra(monkeypatch):
    import sys

    from quadenv.baselines import reproduce

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if matplotlib were not installed
    with pytest.raises(SystemExit, match=r"quadenv\[plot\]"):
        reproduce._pyplot()


@pytest.mark.slow
def test_reproduce_writes_every_figure_and_the_numbers(tmp_path):
    import json

    from quadenv.baselines.reproduce import main

    pytest.importorskip("matplotlib")
    assert main(["--out", str(tmp_path)]) == 0
    numbers = json.loads((tmp_path / "numbers.json").read_text())
    for figure in (2, 3, 4, 5, 6, 7, 10, 11, 12, 13, 15, 16, 17):
        assert list(tmp_path.glob(f"fig{figure:02d}_*.png")), figure
    assert numbers["section4"]["x_at_5s_m"] > 1.0
    assert numbers["section5_1"]["leg_length_m"]["sampled"] == pytest.approx(0.671, abs=5e-4)
    paper = numbers["section5_2"]["paper_phi_table3"]
    assert paper["x_peak_m"] == pytest.approx(0.71, abs=0.015) and paper["completed"]
    assert not numbers["section5_2"]["corrected_phi_table3"]["completed"]
    assert numbers["section5_2"]["corrected_phi_shipped"]["completed"]
