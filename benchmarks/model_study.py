"""Figures of the model that follow from its parameters and equations (docs/model.md and the pages
that cite them), printed as one JSON object:

* ``newton_euler_vs_euler_lagrange``: the largest relative difference between the Euler-angle
  accelerations of the two forms (``quadenv.sim.dynamics`` through Eq. 12, ``quadenv.sim.lagrange``'s
  Eq. 20 with errata E4-E7) over ``tests/test_lagrange.py``'s 1,000 random states and rotor
  speeds, for Table 1 and for a body with Ixx != Iyy;
* ``luukkonen2011`` and ``crazyflie21``: each preset's hover rotor speed, thrust and weight,
  thrust-to-weight, roll-torque limit, drag per mass, and the bound (T_max + m g) / A on its speed
  in still air (linear drag: no speed above it can be held or reached from below); for the
  Crazyflie also the moment arm of its 'x' mixer, the roll torque about a diagonal, its hover speed
  on Foerster's PWM map, how far apart Ixx and Iyy are and how much a 45-degree turn about z
  changes them, and the thrust its k predicts at the speed of Bitcraze's thrust table's row for
  27 g;
* ``rk4_tumbling``: torque-free tumbling (rotors balanced at hover, drag and the gyroscopic term
  off: ``tests/test_dynamics.py``'s free rigid body, body rates (2, -1.5, 8) rad/s, and the same
  scaled to a spin of 20 rad/s) stepped by one RK4 step per 10 ms control period for 10 s: the
  largest relative change of the inertial angular momentum, and the largest attitude error (the
  angle of R_ref^T R) against RK4 at 10 us.

Nothing here is timed: the figures depend on the code alone.

    python benchmarks/model_study.py > docs/results/model_study.json
"""

from __future__ import annotations

import json
import math
import platform
import sys

import numpy as np

import quadenv
from quadenv.sim import lagrange as lg
from quadenv.sim.dynamics import rotation_matrix, state_derivative, step
from quadenv.sim.params import QuadParams
from quadenv.sim.rotors import rotor_wrench

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
PWM_RPM_PER_COUNT, PWM_RPM_AT_ZERO, PWM_MAX = 0.2685, 4070.3, 65535  # Foerster's map
BITCRAZE_TABLE_RPM = 15924.0  # the lower row of Bitcraze's 2015 thrust table around 27 g


def random_flight(n: int = 1000, seed: int = 0):
    """tests/test_lagrange.py's states: |phi|, |theta| <= 75 degrees, rates up to 5 rad/s, rotor
    speeds over Table 1's whole range."""
    rng = np.random.default_rng(seed)
    states = np.zeros((n, 12))
    states[:, 0:3] = rng.normal(size=(n, 3))
    states[:, 3:5] = rng.uniform(-1.3, 1.3, (n, 2))
    states[:, 5] = rng.uniform(-np.pi, np.pi, n)
    states[:, 6:9] = rng.normal(size=(n, 3))
    states[:, 9:12] = rng.uniform(-5.0, 5.0, (n, 3))
    return states, rng.uniform(0.0, 880.0, (n, 4))


def largest_relative_difference(params: QuadParams) -> float:
    states, omegas = random_flight()
    eta, nu = states[:, 3:6], states[:, 9:12]
    eta_dot = np.einsum("nij,nj->ni", lg.W_eta_inv(eta), nu)
    tau_B = rotor_wrench(omegas, params)[:, 1:]
    gamma = lg.gyroscopic_torque(nu, omegas, params)
    el = lg.eta_ddot(eta, eta_dot, tau_B, params, gamma=gamma)
    nu_dot = state_derivative(states, omegas, params)[:, 9:12]
    ne = lg.eta_ddot_from_body(eta, nu, nu_dot)
    return float(np.max(np.linalg.norm(el - ne, axis=-1) / np.linalg.norm(ne, axis=-1)))


def vehicle(p: QuadParams) -> dict:
    weight = p.m * p.g
    return {
        "hover_omega_rad_s": p.hover_omega,
        "hover_omega_rpm": p.hover_omega / RPM,
        "omega_max_rad_s": p.omega_max,
        "max_thrust_N": p.max_thrust,
        "weight_N": weight,
        "thrust_to_weight": p.thrust_to_weight,
        "max_roll_torque_mNm": 1e3 * p.max_roll_torque,
        "drag_per_mass_1_per_s": p.Ax / p.m,
        "drag_time_m_over_A_s": p.m / p.Ax,
        "speed_bound_still_air_m_s": (p.max_thrust + weight) / p.Ax,
    }


def crazyflie(p: QuadParams) -> dict:
    hover_rpm = p.hover_omega / RPM
    turned_xx = 0.5 * (p.Ixx + p.Iyy)  # Ixx of the frame turned 45 degrees about z
    return {
        **vehicle(p),
        "x_mixer_arm_mm": 1e3 * p.l / math.sqrt(2.0),
        "diagonal_roll_torque_mNm": 1e3 * math.sqrt(2.0) * p.max_roll_torque,
        "hover_pwm_fraction": (hover_rpm - PWM_RPM_AT_ZERO) / PWM_RPM_PER_COUNT / PWM_MAX,
        "omega_max_rpm": p.omega_max / RPM,
        "b_over_k_mm": 1e3 * p.b / p.k,
        "Iyy_over_Ixx_minus_1_percent": 100.0 * (p.Iyy / p.Ixx - 1.0),
        "turned_45deg_inertia_change_percent": 100.0
        * max(abs(turned_xx / p.Ixx - 1.0), abs(turned_xx / p.Iyy - 1.0)),
        "thrust_at_bitcraze_table_rpm_g": 1e3 * 4.0 * p.k * (BITCRAZE_TABLE_RPM * RPM) ** 2 / p.g,
    }


def tumbling(rates, duration: float = 10.0, dt: float = 0.01) -> dict:
    """One RK4 step per ``dt`` against 1,000, torque-free, from hover with body ``rates``."""
    p = QuadParams()
    inertia = p.inertia
    omega = np.full(4, p.hover_omega)
    coarse = np.zeros(12)
    coarse[9:12] = rates
    fine = coarse.copy()

    def momentum(state):
        return rotation_matrix(state[3:6]) @ (inertia * state[9:12])

    L0 = momentum(coarse)
    worst_L = worst_angle = 0.0
    free = {"drag": False, "gyroscopic": False}
    for _ in range(round(duration / dt)):
        coarse = step(coarse, omega, dt, p, **free)
        fine = step(fine, omega, dt, p, substeps=1000, **free)
        worst_L = max(worst_L, float(np.linalg.norm(momentum(coarse) - L0) / np.linalg.norm(L0)))
        relative = rotation_matrix(fine[3:6]).T @ rotation_matrix(coarse[3:6])
        # |R - I|_F = sqrt(8) sin(angle / 2), accurate for small angles (unlike the trace)
        half = min(1.0, float(np.linalg.norm(relative - np.eye(3))) / math.sqrt(8.0))
        worst_angle = max(worst_angle, math.degrees(2.0 * math.asin(half)))
    return {
        "body_rates_rad_s": list(rates),
        "spin_rad_s": float(np.linalg.norm(rates)),
        "momentum_relative_change": worst_L,
        "attitude_error_deg": worst_angle,
    }


def main() -> int:
    import numba

    study = {
        "versions": (
            f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__},"
            f" quadenv {quadenv.__version__}"
        ),
        "newton_euler_vs_euler_lagrange": {
            "states": 1000,
            "table1": largest_relative_difference(QuadParams()),
            "asymmetric": largest_relative_difference(QuadParams(Iyy=6.0e-3)),
        },
        "luukkonen2011": vehicle(QuadParams.preset("luukkonen2011")),
        "crazyflie21": crazyflie(QuadParams.preset("crazyflie21")),
        "rk4_tumbling": [tumbling((2.0, -1.5, 8.0)), tumbling((5.0, -3.75, 20.0))],
    }
    json.dump(study, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
