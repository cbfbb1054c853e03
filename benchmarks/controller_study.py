"""The paper's controllers beyond the key numbers of ``quadenv reproduce``: stability margins of
the integrated PD at hover, its flights at the environments' 100 Hz, and the baselines in the env.

Printed as one JSON object (docs/paper-reproduction.md quotes it, from docs/results/):

* ``rate_100hz``: Section 4 and Section 5.2 flown as ``quadenv reproduce`` flies them, with the
  controller and the RK4 step at 10 ms instead of 1 ms, and the largest change of a position
  figure of docs/paper-reproduction.md's tables against the 1 ms runs;
* ``section5_1``: the pitch angle in the middle of the coast (3 s) of the open-loop feed-forward
  flight;
* ``section5_2``: the printed-phi run's y peak; the corrected-phi Table 3 run's times at which each
  axis's error first passes 0.5 m and 1 m, and where it stops (20 m from the reference);
* ``table1`` and ``crazyflie21``: for each vehicle's gains (``SHIPPED``, ``CRAZYFLIE21``) the
  decay rates [1/s] of the slowest mode of each block on the nominal vehicle and on every plant
  variant of :func:`quadenv.baselines.tuning.plant_variants`, the worst case and where it is, the
  damping ratio of the slowest mode of each block (nominal), the longest motor lag the loop stays
  stable with, the step test, and the steady offset in a 1 m/s wind, F / (m K_P);
* ``table3``: the largest K_y,P that keeps Table 3's loop stable with the corrected and with the
  printed phi; Table 3's z pole at 100 Hz, its growth rate at other rates and on a vehicle 20 %
  lighter, and the largest K_z,DD that keeps z stable on each; the steady x offset in a 1 m/s wind;
* ``crazyflie21_env``: Section 4's start in the Hover env on the Crazyflie, flown by
  ``PDStabiliserPolicy`` (with and without the motor lag) and ``HoverCascadePolicy``, and Table 1's
  for comparison;
* ``checkpoint_tracker``: when ``CheckpointTrackerPolicy`` reaches the last checkpoint of the
  default course, in each action mode and in wind and gusts; the steady wind past which its offset
  F / (m K_P) leaves the checkpoints' reach radius.

Nothing here is timed: the figures depend on the code alone.

    python benchmarks/controller_study.py > docs/results/controller_study.json
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import sys

import gymnasium as gym
import numpy as np

import quadenv
from quadenv.baselines.controllers import CRAZYFLIE21, SHIPPED, TABLE3
from quadenv.baselines.policies import (
    CheckpointTrackerPolicy,
    HoverCascadePolicy,
    PDStabiliserPolicy,
)
from quadenv.baselines.reproduce import (
    numbers_section4,
    numbers_section5_2,
    simulate_section4,
    simulate_section5_1,
    simulate_section5_2,
)
from quadenv.baselines.tuning import _BLOCKS, decay_rates, hover_jacobian, plant_variants, step_test
from quadenv.sim.actions import ACTION_MODES
from quadenv.sim.params import QuadParams

HOVER, CHECKPOINT = "quadenv/Hover-v0", "quadenv/Checkpoint-v0"
DT = 0.01  # the environments' control period [s]
WIND = {"wind_velocity": (1.0, 0.5, 0.0), "gust_std": 0.5}  # tests/test_policies.py's
REACH_RADIUS = 0.2  # [m], the Checkpoint task's default


def slowest_eigenvalues(gains, params=None, plant=None, dt=DT, **kwargs) -> dict[str, complex]:
    """The eigenvalue of largest modulus of each block (x, y, z, psi) of one control period."""
    jac = hover_jacobian(gains, params, plant, dt=dt, **kwargs)
    lag = jac.shape[0] > 17
    out = {}
    for name, idx in _BLOCKS.items():
        idx = idx + ([{"z": 17, "y": 18, "x": 19, "psi": 20}[name]] if lag else [])
        values = np.linalg.eigvals(jac[np.ix_(idx, idx)])
        out[name] = complex(values[np.argmax(np.abs(values))])
    return out


def damping_ratio(z: complex, dt: float = DT) -> float:
    """The damping ratio of the continuous mode s = ln(z) / dt (1 for a real positive z)."""
    s = np.log(complex(z)) / dt
    return float(-s.real / abs(s))


def worst_case(gains, params=None) -> dict:
    """Decay rates of every block on every plant variant, and the smallest."""
    rates = {name: decay_rates(gains, params, plant) for name, plant in plant_variants(params).items()}
    plant, block = min(((p, b) for p in rates for b in rates[p]), key=lambda pb: rates[pb[0]][pb[1]])
    return {"rates": rates, "worst": rates[plant][block], "worst_plant": plant, "worst_block": block}


def bisect(stable, low: float, high: float, steps: int = 40) -> float:
    """The boundary between ``stable(low)`` (True) and ``stable(high)`` (False)."""
    assert stable(low) and not stable(high), (low, high)
    for _ in range(steps):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return 0.5 * (low + high)


def longest_stable_lag(gains, params=None) -> float:
    """The motor time constant [s] up to which every block of the loop decays (nominal vehicle)."""
    p = params or QuadParams()
    return bisect(
        lambda tau: min(decay_rates(gains, p, p.replace(motor_tau=tau)).values()) > 0, 1e-3, 1.0
    )


def vehicle_study(gains, params=None) -> dict:
    p = params or QuadParams()
    slowest = slowest_eigenvalues(gains, p)
    wind_force = p.Ax * 1.0  # [N], the drag of a 1 m/s wind
    return {
        "nominal_decay_rates_1_per_s": decay_rates(gains, p),
        "plant_variants": worst_case(gains, p),
        "damping_ratio_nominal": {name: damping_ratio(z) for name, z in slowest.items()},
        "longest_stable_motor_lag_s": longest_stable_lag(gains, p),
        "step_test_passes": step_test(gains, p),
        "wind_1m_s_force_N": wind_force,
        "wind_1m_s_offset_m": wind_force / (p.m * gains.position_p[0]),
    }


def table3_study() -> dict:
    def y_stable(phi_formula):
        def stable(k):
            g = dataclasses.replace(TABLE3, position_p=(1.85, k, 1.85))
            return decay_rates(g, phi_formula=phi_formula)["y"] > 0

        return stable

    light = QuadParams().replace(m=0.8 * QuadParams().m)

    def z_stable(plant):
        def stable(k):
            g = dataclasses.replace(TABLE3, position_dd=(1.0, 1.0, k))
            return decay_rates(g, plant=plant, phi_formula="paper")["z"] > 0

        return stable

    z_pole = slowest_eigenvalues(TABLE3, phi_formula="paper")["z"]
    z_pole_light = slowest_eigenvalues(TABLE3, plant=light, phi_formula="paper")["z"]
    growth = {
        f"{1000 * dt:g} ms": -decay_rates(TABLE3, phi_formula="paper", dt=dt)["z"]
        for dt in (0.001, 0.005, 0.01, 0.02)
    }
    growth_light = -math.log(abs(z_pole_light)) / DT
    return {
        "largest_stable_k_y_p": {
            "corrected_phi": bisect(y_stable("corrected"), 0.1, 8.55),
            "paper_phi": bisect(y_stable("paper"), 0.1, 50.0),
        },
        "z_pole_100Hz": z_pole.real,
        "z_pole_100Hz_imag": z_pole.imag,
        "z_growth_rate_1_per_s": growth,
        "z_e_folding_time_s": 1.0 / growth["10 ms"],
        "z_pole_100Hz_mass_x0.8": z_pole_light.real,
        "z_growth_rate_mass_x0.8_1_per_s": -growth_light,
        "z_e_folding_time_mass_x0.8_s": -1.0 / growth_light,
        "wind_1m_s_offset_x_m": QuadParams().Ax * 1.0 / (QuadParams().m * TABLE3.position_p[0]),
        "largest_stable_k_z_dd": {
            "nominal": bisect(z_stable(None), 0.1, 1.5),
            "mass x0.8": bisect(z_stable(light), 0.1, 1.5),
        },
    }


def rate_100hz() -> dict:
    s4 = {dt: numbers_section4(simulate_section4(dt=dt)) for dt in (1e-3, DT)}
    s52 = {
        name: {dt: numbers_section5_2(simulate_section5_2(g, phi, dt=dt)) for dt in (1e-3, DT)}
        for name, g, phi in (
            ("paper_phi_table3", TABLE3, "paper"),
            ("corrected_phi_shipped", SHIPPED, "corrected"),
        )
    }

    def figures4(n):
        return [n["x_at_5s_m"], n["y_at_5s_m"], n["z_at_5s_m"], *n["final_position_m"]]

    def figures52(n):
        return [n["x_peak_m"], *n["max_abs_error_m"], *n["max_abs_error_after_10s_m"]]

    changes = [abs(a - b) for a, b in zip(figures4(s4[1e-3]), figures4(s4[DT]))]
    for runs in s52.values():
        changes += [abs(a - b) for a, b in zip(figures52(runs[1e-3]), figures52(runs[DT]))]
    return {
        "section4": s4[DT],
        "section5_2": {name: runs[DT] for name, runs in s52.items()},
        "largest_change_of_a_position_figure_m": max(changes),
    }


def section5_1_study() -> dict:
    flight = simulate_section5_1()
    i = int(np.argmin(np.abs(flight.t - 3.0)))
    return {"theta_at_3s_deg": math.degrees(flight.states[i, 4])}


def section5_2_study() -> dict:
    paper = simulate_section5_2(TABLE3, "paper")
    i = int(np.argmax(paper.states[:, 1]))
    corrected = simulate_section5_2(TABLE3, "corrected")
    error = np.abs(corrected.states[:, 0:3] - corrected.reference)

    def first_time(axis, threshold):
        k = np.flatnonzero(error[:, axis] > threshold)
        return float(corrected.t[k[0]]) if len(k) else None

    return {
        "paper_phi_table3_y_peak_m": float(paper.states[i, 1]),
        "paper_phi_table3_y_peak_time_s": float(paper.t[i]),
        "corrected_phi_table3_error_first_over_s": {
            f"{threshold:g} m": {axis: first_time(k, threshold) for k, axis in enumerate("xyz")}
            for threshold in (0.5, 1.0)
        },
        "corrected_phi_table3_stops_at_s": float(corrected.t[-1]),
    }


def section4_in_env(cls, params, **kwargs) -> np.ndarray:
    """The states of 10 s from Section 4's start, xi = (0, 0, 1) m, eta = (10, 10, 10) degrees at
    rest, towards z = 0, in the Hover env (tests/test_presets.py's flight)."""
    env = gym.make(HOVER, params=params, target=(0.0, 0.0, 0.0), **kwargs)
    policy = cls(env)
    start = np.r_[0.0, 0.0, 1.0, np.radians([10.0, 10.0, 10.0]), np.zeros(6)]
    obs, _ = env.reset(seed=0, options={"state": start})
    states = []
    for _ in range(1000):
        action, _ = policy.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        states.append(info["state"])
    return np.array(states)


def after_5s(states) -> dict:
    late = states[500:]
    return {
        "max_abs_z_m": float(np.abs(late[:, 2]).max()),
        "max_abs_position_m": float(np.abs(late[:, 0:3]).max()),
        "max_abs_angle_deg": float(np.degrees(np.abs(late[:, 3:6])).max()),
        "x_at_10s_m": float(states[-1, 0]),
    }


def crazyflie_env_study() -> dict:
    return {
        "stabiliser": after_5s(section4_in_env(PDStabiliserPolicy, "crazyflie21")),
        "stabiliser_without_motor_lag": after_5s(
            section4_in_env(PDStabiliserPolicy, "crazyflie21", disturbances={"motor_tau": 0.0})
        ),
        "stabiliser_table1": after_5s(section4_in_env(PDStabiliserPolicy, "luukkonen2011")),
        "cascade": after_5s(section4_in_env(HoverCascadePolicy, "crazyflie21")),
    }


def course_time(seed: int = 0, **kwargs) -> float | None:
    """Seconds to the last checkpoint of the default course (None: not reached)."""
    env = gym.make(CHECKPOINT, **kwargs)
    policy = CheckpointTrackerPolicy(env)
    obs, _ = env.reset(seed=seed)
    for k in range(10**6):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            return (k + 1) * env.unwrapped.dt if info.get("is_success") else None
    return None


def tracker_study() -> dict:
    p = QuadParams()
    return {
        "default_course_s": {mode: course_time(action_mode=mode) for mode in ACTION_MODES},
        "wind": WIND,
        "wind_speed_m_s": float(np.linalg.norm(WIND["wind_velocity"])),
        "in_wind_s": {str(seed): course_time(seed, disturbances=WIND) for seed in (0, 1, 2)},
        "reach_radius_m": REACH_RADIUS,
        "steady_wind_limit_m_s": REACH_RADIUS * p.m * SHIPPED.position_p[0] / p.Ax,
    }


def main() -> int:
    import numba

    cf = QuadParams.preset("crazyflie21")
    study = {
        "versions": (
            f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__},"
            f" quadenv {quadenv.__version__}"
        ),
        "rate_100hz": rate_100hz(),
        "section5_1": section5_1_study(),
        "section5_2": section5_2_study(),
        "table1": vehicle_study(SHIPPED),
        "table3": table3_study(),
        "crazyflie21": {
            **vehicle_study(CRAZYFLIE21, cf),
            "shipped_gains_plant_variants": worst_case(SHIPPED, cf),
        },
        "crazyflie21_env": crazyflie_env_study(),
        "checkpoint_tracker": tracker_study(),
    }
    json.dump(study, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
