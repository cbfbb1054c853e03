"""Stability analysis of the integrated PD at hover, and the search that found :data:`SHIPPED`
(and, on the Crazyflie preset, :data:`CRAZYFLIE21`).

The closed loop is the integrated PD (:class:`~quadenv.baselines.controllers.IntegratedPD`) sampled every
``dt`` with its rotor speeds held (the env's zero-order hold), the model of
:func:`quadenv.sim.dynamics.step` in between and, where the plant has one, the first-order motor lag
that the env simulates. Its state is the vehicle's 12-state, the controller's memory (previous
velocity, previous commanded roll and pitch) and, with a motor lag, the four rotor speeds.
:func:`hover_jacobian` linearises one control period of that loop at hover by central differences;
its eigenvalues z give decay rates ``-ln|z| / dt`` [1/s] (negative: unstable).

At hover the linearised loop splits into four independent blocks: x with pitch, y with roll, z,
and yaw (:func:`decay_rates` reports each).

``python -m quadenv.baselines.tuning`` reruns the search of :func:`search_gains` (``--params
crazyflie21``: on the Crazyflie).
"""

from __future__ import annotations

import numpy as np

from quadenv.baselines.controllers import IntegratedPD, IntegratedPDGains
from quadenv.baselines.trajectory import TrajectorySample
from quadenv.sim.conventions import (
    ETA,
    PHI,
    POS,
    PSI,
    RATES,
    ROTOR_YAW_SIGN,
    THETA,
    VEL,
    VX,
    VY,
    VZ,
    P,
    Q,
    R,
    X,
    Y,
    Z,
)
from quadenv.sim.dynamics import step
from quadenv.sim.lagrange import W_eta_inv
from quadenv.sim.params import PRESETS, QuadParams
from quadenv.sim.rotors import lag_factors, mix, rotor_inertia_yaw_torque, rotor_lag

# Indices of each block in the loop state [s (12), v_prev (3), eta_c_prev (2), rotor combinations].
_BLOCKS = {
    "x": [X, VX, THETA, Q, 12, 16],
    "y": [Y, VY, PHI, P, 13, 15],
    "z": [Z, VZ, 14],
    "psi": [PSI, R],
}
# Rotor speed deviations as the combinations that drive each block (collective, roll, pitch, yaw).
_ROTOR_COMBINATIONS = np.array([[1, 1, 1, 1], [0, -1, 0, 1], [-1, 0, 1, 0], ROTOR_YAW_SIGN], float)
_ROTOR_BLOCK = {"z": 17, "y": 18, "x": 19, "psi": 20}


def _python(function):
    """The Python source of a compiled per-env function, to run it on numpy arrays."""
    return getattr(function, "py_func", function)


def plant_variants(params: QuadParams | None = None) -> dict[str, QuadParams]:
    """The vehicles the gains must stay stable on: nominal, mass +-20 %, inertia x0.5 and x2,
    and a motor lag 30 ms longer than the nominal's (30 ms on Table 1, which has none; 102 ms on
    the Crazyflie's 72 ms). The controller always uses the nominal parameters, and models no lag."""
    p = params or QuadParams()
    inertia = ("Ixx", "Iyy", "Izz")
    lag = p.motor_tau + 0.03
    return {
        "nominal": p,
        "mass x0.8": p.replace(m=0.8 * p.m),
        "mass x1.2": p.replace(m=1.2 * p.m),
        "inertia x0.5": p.replace(**{n: 0.5 * getattr(p, n) for n in inertia}),
        "inertia x2": p.replace(**{n: 2.0 * getattr(p, n) for n in inertia}),
        f"motor lag {1000.0 * lag:g} ms": p.replace(motor_tau=lag),
    }


def _hold(n: int) -> TrajectorySample:
    zero = np.zeros((n, 3))
    return TrajectorySample(zero, zero, zero, zero, zero)


def closed_loop_step(controller, state, rotor, reference, plant: QuadParams, substeps: int = 1):
    """One control period: the controller's wrench, the mixer (nominal parameters), the plant.

    state (N, 12), rotor (N, 4) [rad/s]: the rotor speeds (used with a motor lag). Returns the new
    state, the new rotor speeds and where the mixer saturated (N,).
    """
    eta = state[:, ETA]
    eta_dot = np.einsum("nij,nj->ni", W_eta_inv(eta), state[:, RATES])
    wrench = controller(state[:, POS], state[:, VEL], eta, eta_dot, reference)
    command, saturated = mix(wrench, controller.params, return_saturated=True)
    h = controller.dt / substeps
    if plant.motor_tau <= 0.0:
        return step(state, command, controller.dt, plant, substeps=substeps), command, saturated
    rigid = plant.replace(motor_tau=0.0)  # step() holds rotor speeds; the lag is applied here
    # The env's motor lag (quadenv.sim.rotors.lag_factors, rotor_lag, rotor_inertia_yaw_torque, run
    # here on columns of arrays), discretised differently on purpose: step() holds the rotor
    # speeds, so each substep holds the lag's mid-step speeds and reaction torque, and the rotors
    # then move on exactly to the end of the substep.
    _, e_half, e_end, inv_tau = _python(lag_factors)(plant.motor_tau, h)
    vehicle = plant.as_tuple()
    cmd = tuple(command.T)
    for _ in range(substeps):
        mid, rotor_dot = _python(rotor_lag)(tuple(rotor.T), cmd, e_half, inv_tau)
        yaw = _python(rotor_inertia_yaw_torque)(rotor_dot, vehicle)
        torque = np.stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw], axis=-1)
        state = step(state, np.stack(mid, axis=-1), h, rigid, torque=torque)
        rotor = np.stack(_python(rotor_lag)(tuple(rotor.T), cmd, e_end, inv_tau)[0], axis=-1)
    return state, rotor, saturated


def hover_jacobian(
    gains: IntegratedPDGains,
    params: QuadParams | None = None,
    plant: QuadParams | None = None,
    *,
    dt: float = 0.01,
    substeps: int = 1,
    phi_formula: str = "corrected",
    h: float = 1e-6,
) -> np.ndarray:
    """Jacobian of one control period of the closed loop at hover, shape (n, n).

    n = 17, or 21 with a motor lag (the rotor speeds as the combinations of ``_ROTOR_COMBINATIONS``).
    params: what the controller knows (default Table 1); plant: the simulated vehicle (default the
    same).
    """
    params = params or QuadParams()
    plant = plant or params
    lag = plant.motor_tau > 0.0
    n = 21 if lag else 17
    z = np.zeros((2 * n, n))
    z[0::2] += h * np.eye(n)
    z[1::2] -= h * np.eye(n)
    controller = IntegratedPD(params, gains, dt=dt, phi_formula=phi_formula, num_envs=2 * n)
    controller.set_memory(z[:, 12:15], z[:, 15:17])
    rotor = np.full((2 * n, 4), params.hover_omega)
    if lag:
        rotor = rotor + z[:, 17:21] @ np.linalg.inv(_ROTOR_COMBINATIONS).T
    state, rotor, _ = closed_loop_step(controller, z[:, :12], rotor, _hold(2 * n), plant, substeps)
    velocity_prev, eta_c_prev = controller.memory()
    parts = [state, velocity_prev, eta_c_prev]
    if lag:
        parts.append((rotor - params.hover_omega) @ _ROTOR_COMBINATIONS.T)
    z_next = np.concatenate(parts, axis=1)
    return ((z_next[0::2] - z_next[1::2]) / (2.0 * h)).T


def decay_rates(gains: IntegratedPDGains, params=None, plant=None, **kwargs) -> dict[str, float]:
    """Decay rate [1/s] of the slowest mode of each block (x, y, z, psi); negative: unstable."""
    plant = plant or params or QuadParams()
    jac = hover_jacobian(gains, params, plant, **kwargs)
    dt = kwargs.get("dt", 0.01)
    rates = {}
    for name, idx in _BLOCKS.items():
        idx = idx + ([_ROTOR_BLOCK[name]] if jac.shape[0] > 17 else [])
        radius = np.abs(np.linalg.eigvals(jac[np.ix_(idx, idx)])).max()
        rates[name] = float(-np.log(radius) / dt)
    return rates


def worst_decay_rate(gains: IntegratedPDGains, params: QuadParams | None = None, **kwargs) -> float:
    """The smallest decay rate over every block and every plant of :func:`plant_variants`."""
    return min(
        min(decay_rates(gains, params, plant, **kwargs).values())
        for plant in plant_variants(params).values()
    )


def step_test(gains: IntegratedPDGains, params: QuadParams | None = None, *, dt: float = 0.01,
              duration: float = 5.0) -> bool:  # fmt: skip
    """Whether the loop flies from (1, 1, 1) m, eta = (10, 10, 30) degrees, at rest, to hover at
    the origin within ``duration`` (every coordinate within 5 cm) without ever saturating a rotor."""
    params = params or QuadParams()
    controller = IntegratedPD(params, gains, dt=dt)
    state = np.zeros((1, 12))
    state[0, POS] = 1.0
    state[0, ETA] = np.radians([10.0, 10.0, 30.0])
    rotor = np.full((1, 4), params.hover_omega)
    for _ in range(round(duration / dt)):
        state, rotor, saturated = closed_loop_step(controller, state, rotor, _hold(1), params)
        if saturated[0] or not np.all(np.isfinite(state)) or np.abs(state).max() > 100.0:
            return False
    return bool(np.abs(state[0, POS]).max() < 0.05)


SEARCH_NAMES = ("k_p", "k_d", "k_dd", "att_p", "att_d", "z_p", "z_d", "z_dd", "yaw_p", "yaw_d")
SEARCH_LOW = (0.1, 0.1, 0.01, 1.0, 0.3, 0.1, 0.1, 0.01, 0.5, 0.3)
SEARCH_HIGH = (50.0, 30.0, 1.0, 1000.0, 100.0, 50.0, 30.0, 0.95, 500.0, 100.0)


def gains_from_vector(v) -> IntegratedPDGains:
    """Gains from the 10 search variables (x and y share theirs; roll and pitch share theirs)."""
    k_p, k_d, k_dd, att_p, att_d, z_p, z_d, z_dd, yaw_p, yaw_d = (float(x) for x in v)
    return IntegratedPDGains(
        position_p=(k_p, k_p, z_p),
        position_d=(k_d, k_d, z_d),
        position_dd=(k_dd, k_dd, z_dd),
        attitude_p=(att_p, att_p, yaw_p),
        attitude_d=(att_d, att_d, yaw_d),
    )


def search_gains(seed: int = 0, n_random: int = 2000, n_refine: int = 3000, verbose: bool = False,
                 params: QuadParams | None = None):  # fmt: skip
    """Random search, then a shrinking local search, in the logarithms of the gains.

    Objective: :func:`worst_decay_rate` (all blocks, all :func:`plant_variants` of ``params``,
    default Table 1), to maximise; constraint: :func:`step_test` on ``params``. Returns (gains,
    objective).
    """
    rng = np.random.default_rng(seed)
    low, high = np.log(SEARCH_LOW), np.log(SEARCH_HIGH)
    best_value, best = -np.inf, None

    def consider(x):
        nonlocal best_value, best
        gains = gains_from_vector(np.exp(x))
        value = worst_decay_rate(gains, params)
        if value > best_value and step_test(gains, params):
            best_value, best = value, x

    for _ in range(n_random):
        consider(rng.uniform(low, high))
    if best is None:
        raise RuntimeError("no random gains passed the step test; raise n_random")
    scale = 0.3
    for i in range(n_refine):
        consider(np.clip(best + rng.normal(0.0, scale, best.shape), low, high))
        if (i + 1) % 500 == 0:
            scale *= 0.6
            if verbose:
                print(f"  refine {i + 1}: worst decay rate {best_value:.3f} 1/s")
    return gains_from_vector(np.exp(best)), best_value


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m quadenv.baselines.tuning",
        description="Rerun the search for integrated-PD gains (corrected phi formula).",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--random", type=int, default=2000, help="random candidates (default 2000)")
    parser.add_argument("--refine", type=int, default=3000, help="local candidates (default 3000)")
    parser.add_argument(
        "--params", choices=PRESETS, default=PRESETS[0], help="the vehicle (default: Table 1's)"
    )
    args = parser.parse_args(argv)
    params = QuadParams.preset(args.params)
    gains, value = search_gains(args.seed, args.random, args.refine, verbose=True, params=params)
    print(f"worst-case decay rate {value:.3f} 1/s with")
    for name, v in zip(SEARCH_NAMES, (gains.position_p[0], gains.position_d[0], gains.position_dd[0],
                                      gains.attitude_p[0], gains.attitude_d[0], gains.position_p[2],
                                      gains.position_d[2], gains.position_dd[2], gains.attitude_p[2],
                                      gains.attitude_d[2])):  # fmt: skip
        print(f"  {name:6s} {v:9.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
