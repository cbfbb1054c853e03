"""Order of accuracy of the integrators, and what substeps mean.

A non-trivial flight: constant rotor speeds away from hover (net roll, pitch and yaw torques) from
a tilted, rotating, moving start, over 1 s. The reference is RK4 at 0.05 ms, converged to about
1e-13 there. Halving the step must divide the global error by about 2^4 = 16 for RK4 and by 2 for
explicit Euler.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quadenv.sim.dynamics import hover_state, step

DURATION = 1.0
OMEGA = np.array([624.0, 612.0, 621.0, 630.0])  # rad/s


def start_state():
    s = hover_state(position=(0.5, -0.2, 1.0))
    s[3:6] = [0.3, -0.2, 0.5]
    s[6:9] = [1.0, -0.5, 0.3]
    s[9:12] = [-0.5, 0.4, 2.0]
    return s


@pytest.fixture(scope="module")
def reference():
    return step(start_state(), OMEGA, DURATION, substeps=20000)


def global_error(method, n, reference):
    return np.abs(step(start_state(), OMEGA, DURATION, method=method, substeps=n) - reference).max()


def test_flight_is_non_trivial_and_away_from_the_singularity(reference):
    s, largest_theta = start_state(), 0.0
    for _ in range(100):
        s = step(s, OMEGA, DURATION / 100, substeps=10)
        largest_theta = max(largest_theta, abs(s[4]))
    assert largest_theta < math.radians(30)
    assert np.abs(reference[3:6] - start_state()[3:6]).max() > 0.5  # the attitude moves a lot
    assert np.abs(reference[9:12] - start_state()[9:12]).max() > 0.5


@pytest.mark.parametrize(("n_coarse", "n_fine"), [(25, 50), (50, 100), (100, 200)])
def test_rk4_is_fourth_order(reference, n_coarse, n_fine):
    coarse, fine = global_error("rk4", n_coarse, reference), global_error("rk4", n_fine, reference)
    assert fine > 1e-11  # well above the reference's own error
    assert 12.0 < coarse / fine < 20.0


@pytest.mark.parametrize(("n_coarse", "n_fine"), [(250, 500), (500, 1000), (1000, 2000)])
def test_euler_is_first_order(reference, n_coarse, n_fine):
    coarse, fine = global_error("euler", n_coarse, reference), global_error("euler", n_fine, reference)
    assert 1.7 < coarse / fine < 2.3


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_convergence_through_repeated_calls(reference, method):
    # The same orders when the flight is stepped call by call (as an env does) instead of with
    # substeps.
    def error(n):
        s = start_state()
        for _ in range(n):
            s = step(s, OMEGA, DURATION / n, method=method)
        return np.abs(s - reference).max()

    if method == "rk4":
        assert 12.0 < error(40) / error(80) < 20.0
    else:
        assert 1.7 < error(400) / error(800) < 2.3


@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize("k", [2, 4, 10])
def test_substeps_equal_repeated_steps(method, k):
    dt = 0.01
    s = start_state()
    repeated = s.copy()
    for _ in range(k):
        repeated = step(repeated, OMEGA, dt / k, method=method)
    # Bit for bit: both take k steps of length dt / k.
    assert np.array_equal(step(s, OMEGA, dt, method=method, substeps=k), repeated)


def test_substeps_are_more_accurate(reference):
    errors = [global_error("rk4", n, reference) for n in (100, 200, 400)]
    assert errors[0] > errors[1] > errors[2]


def test_rk4_stays_fourth_order_with_the_motor_lag():
    """The environments integrate the first-order motor lag exactly at each RK4 stage's time
    (quadenv.sim.rotors.lag_factors); a lag taken at the step's start instead would cut the order to
    one. Rotor commands away from hover, a lag of 50 ms, 0.5 s of flight, substeps halving h."""
    import gymnasium as gym

    import quadenv  # noqa: F401

    def final_state(substeps):
        env = gym.make("quadenv/Hover-v0", disturbances={"motor_tau": 0.05}, substeps=substeps,
                       action_mode="rotor_speeds")  # fmt: skip
        env.reset(seed=0, options={"state": start_state()})
        action = np.array([0.45, 0.40, 0.47, 0.42], dtype=np.float32)  # ~ 560-620 rad/s
        for _ in range(50):
            _, _, terminated, _, _ = env.step(action)
            assert not terminated
        return env.unwrapped.state

    reference = final_state(64)
    errors = [np.max(np.abs(final_state(k) - reference)) for k in (1, 2, 4)]
    assert errors[0] > 1e-9  # the lag matters at this step
    for coarse, fine in itertools.pairwise(errors):
        assert 12.0 < coarse / fine < 20.0
