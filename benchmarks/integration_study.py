"""How accurate is each integrator at the environments' 10 ms control period, and what does it cost?

Two flights of 5 s, each a batch of vehicles, with rotor speeds held over every 10 ms control period
(as an environment holds an action):

(a) closed loop: the PD of Eq. 23 with Table 2's gains, computed every 10 ms from the simulated
    state and turned into rotor speeds by the Eq. 24 mixer (``quadenv.sim.rotors.mix``); the paper's
    Section 4 start (xi = [0, 0, 1] m, eta = [10, 10, 10] deg) and 31 random starts;
(b) open loop: random rotor commands, a new draw every 10 ms (collective +-5 % of hover, each rotor
    a further +-0.5 %), 32 sequences;
(c) the first sequence of (b) with a motor lag of 30 ms (``motor_tau``), flown by the Hover
    environment itself (``action_mode="rotor_speeds"``): its physics step follows the lag exactly
    at each integrator stage's own time (``quadenv.sim.rotors.rotor_lag``), with the ``I_M w_dot``
    yaw reaction; the reference is the same env at 1,000 substeps, so both see the same float32
    actions.

Each integrator is run over both; the error is measured against RK4 at 10 us (1,000 steps per
control period), itself checked against RK4 at 5 us. Cost is derivative evaluations per second of
simulated time and measured wall time of one ``quadenv.sim.dynamics.step`` call per control period for
a batch of 1 and of 1,024 vehicles.

    python benchmarks/integration_study.py
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np

import quadenv

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the sibling helper module
from machine import cpu_name

from quadenv.sim import lagrange
from quadenv.sim.actions import encode_rotor_speeds
from quadenv.sim.dynamics import step
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import mix

CONTROL_DT = 0.01  # [s]
DURATION = 5.0  # [s]
PERIODS = round(DURATION / CONTROL_DT)
BATCH = 32
# (label, method, steps per control period)
INTEGRATORS = [
    ("RK4, 1 step (10 ms)", "rk4", 1),
    ("RK4, 2 steps (5 ms)", "rk4", 2),
    ("RK4, 4 steps (2.5 ms)", "rk4", 4),
    ("RK4, 10 steps (1 ms)", "rk4", 10),
    ("Euler, 1 ms", "euler", 10),
    ("Euler, 0.1 ms (paper)", "euler", 100),
]
MOTOR_TAU = 0.03  # [s], flight (c)
REFERENCE = ("rk4", 1000)
REFERENCE_CHECK = ("rk4", 2000)
EVALS_PER_STEP = {"rk4": 4, "euler": 1}

# Table 2 of the paper.
K_Z_D, K_Z_P = 2.5, 1.5
K_ANGLE_D, K_ANGLE_P = 1.75, 6.0


def pd_wrench(states: np.ndarray, params: QuadParams) -> np.ndarray:
    """Eq. 23 for a batch (N, 12) -> (N, 4): thrust and torques towards hover at z = 0, level."""
    eta = states[:, 3:6]
    eta_dot = np.einsum("nij,nj->ni", lagrange.W_eta_inv(eta), states[:, 9:12])
    z, vz = states[:, 2], states[:, 8]
    thrust = (params.g + K_Z_D * (0.0 - vz) + K_Z_P * (0.0 - z)) * params.m
    thrust = thrust / (np.cos(eta[:, 0]) * np.cos(eta[:, 1]))
    torques = (K_ANGLE_D * (0.0 - eta_dot) + K_ANGLE_P * (0.0 - eta)) * params.inertia
    return np.column_stack([thrust, torques])


def pd_starts(rng: np.random.Generator) -> np.ndarray:
    starts = np.zeros((BATCH, 12))
    starts[:, 2] = 1.0
    starts[0, 3:6] = np.radians(10.0)  # the paper's Section 4 start
    starts[1:, 0:3] = rng.uniform(-1.0, 1.0, (BATCH - 1, 3))
    starts[1:, 3:6] = np.radians(rng.uniform(-20.0, 20.0, (BATCH - 1, 3)))
    starts[1:, 6:9] = rng.uniform(-1.0, 1.0, (BATCH - 1, 3))
    starts[1:, 9:12] = rng.uniform(-1.0, 1.0, (BATCH - 1, 3))
    return starts


def random_commands(rng: np.random.Generator, params: QuadParams) -> np.ndarray:
    collective = 0.05 * rng.uniform(-1.0, 1.0, (PERIODS, BATCH, 1))
    each = 0.005 * rng.uniform(-1.0, 1.0, (PERIODS, BATCH, 4))
    return params.hover_omega * (1.0 + collective + each)  # (PERIODS, BATCH, 4)


def fly_pd(starts, params, method, substeps):
    states = starts.copy()
    for _ in range(PERIODS):
        omega = mix(pd_wrench(states, params), params)
        states = step(states, omega, CONTROL_DT, params, method=method, substeps=substeps)
    return states


def fly_open_loop(commands, params, method, substeps):
    states = np.zeros((BATCH, 12))
    largest_tilt = 0.0
    for omega in commands:
        states = step(states, omega, CONTROL_DT, params, method=method, substeps=substeps)
        largest_tilt = max(largest_tilt, np.abs(states[:, 3:5]).max())
    return states, largest_tilt


def fly_motor_lag(commands, params, method, substeps):
    """One vehicle flown by the Hover env with a motor lag (flight c)."""
    import gymnasium as gym

    env = gym.make(
        "quadenv/Hover-v0", action_mode="rotor_speeds", integrator=method, substeps=substeps,
        params=params, disturbances={"motor_tau": MOTOR_TAU}, target=(0.0, 0.0, 0.0),
        arena_half_extent=1e6, tilt_limit_deg=89.0, max_episode_steps=None,
    ).unwrapped  # fmt: skip
    env.reset(seed=0, options={"state": np.zeros(12)})
    for w_cmd in commands:
        _, _, terminated, _, info = env.step(encode_rotor_speeds(w_cmd, params))
        assert not terminated, info.get("termination_reason")
    return info["state"][None, :]


def errors(states, reference):
    """Largest position error [m] and attitude error [deg] over the batch."""
    position = np.linalg.norm(states[:, 0:3] - reference[:, 0:3], axis=1).max()
    attitude = np.degrees(np.abs(states[:, 3:6] - reference[:, 3:6]).max())
    return position, attitude


def wall_time_per_call(batch, method, substeps, params, repeats):
    rng = np.random.default_rng(0)
    states = np.zeros((batch, 12))
    states[:, 3:6] = rng.uniform(-0.3, 0.3, (batch, 3))
    omega = np.full((batch, 4), params.hover_omega)
    step(states, omega, CONTROL_DT, params, method=method, substeps=substeps)  # compile / warm up
    samples = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            step(states, omega, CONTROL_DT, params, method=method, substeps=substeps)
        samples.append((time.perf_counter() - start) / repeats)
    return min(samples)


def main() -> None:
    import numba

    params = QuadParams()
    rng = np.random.default_rng(2011)
    starts = pd_starts(rng)
    commands = random_commands(rng, params)
    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}")
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__},"
        f" quadenv {quadenv.__version__}"
    )
    print(f"flights: {DURATION:g} s, control period {CONTROL_DT * 1e3:g} ms, batch of {BATCH}")

    clock = time.perf_counter()
    ref_pd = fly_pd(starts, params, *REFERENCE)
    ref_open, tilt = fly_open_loop(commands, params, *REFERENCE)
    lagged = params.replace(motor_tau=MOTOR_TAU)
    ref_lag = fly_motor_lag(commands[:, 0], lagged, *REFERENCE)
    checks = [
        errors(fly_pd(starts, params, *REFERENCE_CHECK), ref_pd),
        errors(fly_open_loop(commands, params, *REFERENCE_CHECK)[0], ref_open),
        errors(fly_motor_lag(commands[:, 0], lagged, *REFERENCE_CHECK), ref_lag),
    ]
    print(
        "reference RK4 at 10 us vs 5 us: "
        + "; ".join(f"({n}) {pos:.1e} m, {att:.1e} deg" for n, (pos, att) in zip("abc", checks))
        + f" ({time.perf_counter() - clock:.0f} s)"
    )
    print(
        f"flight sizes: PD |xi| up to {np.linalg.norm(ref_pd[:, 0:3], axis=1).max():.2f} m at 5 s;"
        f" random flights reach {np.linalg.norm(ref_open[:, 0:3], axis=1).max():.1f} m"
        f" and {np.degrees(tilt):.0f} deg of tilt"
    )
    print()
    header = (
        f"{'integrator':<24}{'evals/s':>9}{'us/call':>9}{'us/env':>8}"
        f"{'(a) pos':>10}{'(a) att':>10}{'(b) pos':>10}{'(b) att':>10}{'(c) pos':>10}{'(c) att':>10}"
    )
    print(header)
    print("-" * len(header))
    for label, method, substeps in INTEGRATORS:
        evals = EVALS_PER_STEP[method] * substeps / CONTROL_DT
        one = wall_time_per_call(1, method, substeps, params, repeats=2000 if substeps < 50 else 400)
        many = wall_time_per_call(1024, method, substeps, params, repeats=20 if substeps < 50 else 3)
        pd_pos, pd_att = errors(fly_pd(starts, params, method, substeps), ref_pd)
        rnd_pos, rnd_att = errors(fly_open_loop(commands, params, method, substeps)[0], ref_open)
        lag_pos, lag_att = errors(fly_motor_lag(commands[:, 0], lagged, method, substeps), ref_lag)
        print(
            f"{label:<24}{evals:>9.0f}{one * 1e6:>9.1f}{many / 1024 * 1e6:>8.2f}"
            + "".join(f"{e:>10.1e}" for e in (pd_pos, pd_att, rnd_pos, rnd_att, lag_pos, lag_att))
        )
    print()
    print("evals/s: derivative evaluations per simulated second; us/call: one step() call per")
    print("control period, batch of 1; us/env: per vehicle in a batch of 1024 (one thread).")
    print("Errors at t = 5 s, largest over the batch: position norm [m], Euler angles [deg];")
    print("(a) closed-loop PD, (b) random commands, (c) random commands with a 30 ms motor lag.")


if __name__ == "__main__":
    main()
