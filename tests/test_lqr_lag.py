"""The LQR and MPC on a vehicle with a motor lag (the Crazyflie preset's 72 ms): the 16-state model
is the env's step with the lag, the policy's rotor-speed estimate is the env's rotor speeds, and
both controllers hold hover and recover from the paper's Section 4 start on the Crazyflie; Table
1's vehicle keeps the 12-state model.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("scipy")

import quadenv  # noqa: F401  (registers the environments)
from quadenv.baselines.lqr import (
    CRAZYFLIE21_WEIGHTS,
    DEFAULT_WEIGHTS,
    LQRPolicy,
    LQRWeights,
    continuous_jacobians,
    discretise,
    hover_model,
    input_scale,
    lqr_gain,
    vehicle_weights,
)
from quadenv.sim.actions import ACTION_MODES
from quadenv.sim.params import QuadParams

HOVER = "quadenv/Hover-v0"
TARGET = np.array([0.0, 0.0, 1.0])
CF = QuadParams.preset("crazyflie21")
ROOT = Path(__file__).resolve().parents[1]
RESULT = ROOT / "docs" / "results" / "lqr_crazyflie21.json"  # benchmarks/lqr_crazyflie21.py


def _osqp():
    pytest.importorskip("osqp")
    from quadenv.baselines.mpc import MPCPolicy

    return MPCPolicy


def _hover_action(params):
    """The thrust_torque action of the hover wrench, in float64."""
    t_min, t_max = params.min_thrust, params.max_thrust
    return np.array([2.0 * (params.m * params.g - t_min) / (t_max - t_min) - 1.0, 0.0, 0.0, 0.0])


def _rows_close(model, fd, tol):
    """Each row within ``tol`` of the finite differences, relative to the row's largest entry."""
    assert model.shape == fd.shape
    scale = 1.0 + np.abs(fd).max(axis=1, keepdims=True)
    np.testing.assert_array_less(np.abs(model - fd) / scale, tol)


# the Crazyflie with its lag; Table 1's vehicle with a lag ten times shorter than its step, where
# the env's RK4 stages see the rotors' jump within the step and the rotors' reaction torque
# I_M w_dot, sampled at the step's start, is large: the model follows the env there too
CASES = [("crazyflie21", None, 1, "rk4"), ("crazyflie21", None, 3, "rk4"),
         ("crazyflie21", None, 2, "euler"), ("luukkonen2011", 1e-3, 1, "rk4")]  # fmt: skip


@pytest.mark.parametrize(("vehicle", "tau", "substeps", "integrator"), CASES)
def test_lagged_linearisation_is_the_envs_step(vehicle, tau, substeps, integrator):
    # central differences of the env's control step at hover with the lag on: the state and
    # rotor speeds after one step, perturbed in each of the 12 states and 4 inputs, give A's
    # rigid-body columns and B; two steps after a perturbed input give A B, whose rotor part (B's
    # last rows, (1 - e^(-dt/tau)) times the mixer) has full rank: they hold A's rotor columns
    params = QuadParams.preset(vehicle)
    model = hover_model(params, 0.01, substeps, integrator, motor_tau=tau)
    tau = params.motor_tau if tau is None else tau
    assert model.num_states == 16 and model.lagged and model.motor_tau == tau
    disturbances = {} if tau == params.motor_tau else {"motor_tau": tau}
    env = gym.make_vec(HOVER, num_envs=40, params=vehicle, substeps=substeps, integrator=integrator,
                       disturbances=disturbances)  # fmt: skip
    hover = np.concatenate([TARGET, np.zeros(9)])
    a_hover = _hover_action(params)
    h = 1e-5
    states, actions = np.tile(hover, (40, 1)), np.tile(a_hover, (40, 1))
    for j in range(12):
        states[2 * j, j] += h
        states[2 * j + 1, j] -= h
    for j in range(8):  # inputs 0-3 twice: rows 24-31 for one step, 32-39 for two
        actions[24 + 2 * j, j % 4] += h
        actions[25 + 2 * j, j % 4] -= h

    def z(info):
        return np.concatenate([info["state"], info["rotor_speeds"] - params.hover_omega], axis=1)

    env.reset(options={"state": states})
    z1 = z(env.step(actions)[4])
    z2 = z(env.step(np.tile(a_hover, (40, 1)))[4])
    A_fd = ((z1[0:24:2] - z1[1:24:2]) / (2 * h)).T
    B_fd = ((z1[24:32:2] - z1[25:32:2]) / (2 * h)).T
    AB_fd = ((z2[32::2] - z2[33::2]) / (2 * h)).T
    _rows_close(model.A[:, :12], A_fd, 1e-8)
    _rows_close(model.B, B_fd, 1e-8)
    _rows_close(model.A @ model.B, AB_fd, 1e-8)
    # the rotor rows in closed form: the lag over dt, and the rigid body does not move the rotors
    e = np.exp(-0.01 / tau)
    np.testing.assert_allclose(model.A[12:, 12:], e * np.eye(4), rtol=1e-12)
    np.testing.assert_array_equal(model.A[12:, :12], 0.0)
    # hover is the equilibrium of the env's step, rotors included
    env.reset(options={"state": np.tile(hover, (40, 1))})
    after = z(env.step(np.tile(a_hover, (40, 1)))[4])
    np.testing.assert_allclose(after[:, :12], np.tile(hover, (40, 1)), atol=1e-15)
    np.testing.assert_allclose(after[:, 12:], 0.0, atol=1e-9 * params.hover_omega)


def test_without_a_lag_the_model_is_the_12_state_one():
    # Table 1's vehicle, and the Crazyflie with motor_tau = 0: the 12-state model of the rigid body
    for params, tau in ((QuadParams(), None), (CF, 0.0)):
        model = hover_model(params, 0.01, motor_tau=tau)
        A_c, B_c = continuous_jacobians(params)
        A, B = discretise(A_c, B_c * input_scale(params), 0.01)
        assert model.num_states == 12 and not model.lagged
        np.testing.assert_array_equal(model.A, A)
        np.testing.assert_array_equal(model.B, B)
    # with a lag the rigid body's own dynamics are the same: the lag acts through the inputs only
    rigid = hover_model(CF.replace(motor_tau=0.0))
    lagged = hover_model(CF)
    np.testing.assert_allclose(lagged.A[:12, :12], rigid.A, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("bad", [-0.01, float("nan"), float("inf"), "0.072", True])
def test_a_bad_motor_tau_raises_naming_it(bad):
    with pytest.raises(ValueError, match="motor_tau"):
        hover_model(CF, motor_tau=bad)
    env = gym.make(HOVER, params="crazyflie21")
    with pytest.raises(ValueError, match="motor_tau"):
        LQRPolicy(env, motor_tau=bad)


def test_the_weights_and_the_model_are_the_nominal_vehicles():
    cf_env, table1_env = gym.make(HOVER, params="crazyflie21"), gym.make(HOVER)
    cf, table1 = LQRPolicy(cf_env), LQRPolicy(table1_env)
    assert cf.weights == CRAZYFLIE21_WEIGHTS and cf.model.num_states == 16
    assert cf.model.motor_tau == CF.motor_tau == hover_model(CF, motor_tau=None).motor_tau
    assert table1.weights == DEFAULT_WEIGHTS and table1.model.num_states == 12
    assert vehicle_weights(CF) == CRAZYFLIE21_WEIGHTS and vehicle_weights(None) == DEFAULT_WEIGHTS
    assert vehicle_weights(CF.replace(m=0.03)) == DEFAULT_WEIGHTS  # not a preset
    assert cf.Q.shape == (16, 16) and np.all(np.diag(cf.Q)[12:] == CRAZYFLIE21_WEIGHTS.rotor)
    # the simulated vehicle's lag (a disturbance) is not what the controller knows: Table 1's
    # design stays the 12-state one, the Crazyflie's the nominal 72 ms
    lagged_table1 = gym.make(HOVER, disturbances={"motor_tau": 0.03})
    np.testing.assert_array_equal(LQRPolicy(lagged_table1).K, table1.K)
    assert LQRPolicy(cf_env, motor_tau=0.0).model.num_states == 12
    # the gain stabilises the lagged model, whose open loop is not stable
    K, _ = lqr_gain(cf.model, cf.Q, cf.R)
    np.testing.assert_array_equal(K, cf.K)
    assert np.abs(np.linalg.eigvals(cf.model.A - cf.model.B @ K)).max() < 1.0
    with pytest.raises(ValueError, match=r"LQRWeights\.rotor"):
        LQRWeights(rotor=-1.0)


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_the_rotor_estimate_is_the_envs_rotor_speeds(mode):
    # from a disturbed start, with the policy alone commanding, step after step; and it restarts
    # at the hover speed with each episode
    env = gym.make(HOVER, params="crazyflie21", action_mode=mode)
    policy = LQRPolicy(env)
    obs, info = env.reset(seed=5)
    np.testing.assert_array_equal(info["rotor_speeds"], CF.hover_omega)
    moved = 0.0
    for _ in range(150):
        action, _ = policy.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        # thrust_rates: the env's rate loop reads the exact body rates, the policy the observed
        # float32 ones
        rtol = 1e-6 if mode == "thrust_rates" else 1e-12
        np.testing.assert_allclose(policy.rotor_estimate[0], info["rotor_speeds"], rtol=rtol)
        moved = max(moved, np.abs(info["rotor_speeds"] - CF.hover_omega).max())
    assert moved > 0.05 * CF.hover_omega  # the rotors did move
    obs, info = env.reset(seed=6)  # a new episode: its rotors start at the hover speed again
    action, _ = policy.predict(obs, episode_start=np.array([True]))
    _, _, _, _, info = env.step(action)
    np.testing.assert_allclose(policy.rotor_estimate[0], info["rotor_speeds"], rtol=rtol)


def _fly(env, policy, steps):
    obs, info = env.reset(seed=0)
    first = info["state"].copy()
    for _ in range(steps):
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        assert not (np.any(terminated) or np.any(truncated))
    return first, info["state"]


def test_lqr_and_mpc_hold_hover_exactly_on_the_crazyflie():
    MPCPolicy = _osqp()
    for cls in (LQRPolicy, MPCPolicy):
        env = gym.make(HOVER, params="crazyflie21")
        policy = cls(env)
        obs, _ = env.reset(options={"state": np.concatenate([TARGET, np.zeros(9)])})
        for _ in range(300):
            action, _ = policy.predict(obs)
            obs, _, terminated, _, info = env.step(action)
            assert not terminated
            assert np.abs(info["state"][0:3] - TARGET).max() < 1e-6, cls.__name__
            assert np.abs(info["state"][3:12]).max() < 1e-5
            np.testing.assert_allclose(info["rotor_speeds"], CF.hover_omega, rtol=1e-6)


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_lqr_and_mpc_hold_hover_from_the_suites_starts_on_the_crazyflie(mode):
    MPCPolicy = _osqp()
    for cls in (LQRPolicy, MPCPolicy):
        env = gym.make_vec(HOVER, num_envs=8, params="crazyflie21", action_mode=mode)
        first, state = _fly(env, cls(env), 400)
        assert np.linalg.norm(first[:, 0:3] - TARGET, axis=1).min() > 0.05  # perturbed starts
        # after 4 s: within 5 mm of the target, level, still
        assert np.abs(state[:, 0:3] - TARGET).max() < 0.005, (cls.__name__, mode)
        assert np.abs(state[:, 3:6]).max() < np.radians(0.5)
        assert np.abs(state[:, 6:9]).max() < 0.01


def test_section4_recovery_of_the_lqr_and_mpc_on_the_crazyflie():
    # the paper's Section 4 start, xi = (0, 0, 1) m and eta = (10, 10, 10) degrees at rest,
    # towards the origin: settled by 5 s within 1 cm and 0.1 degree, ending on the target
    MPCPolicy = _osqp()
    start = np.r_[0.0, 0.0, 1.0, np.radians([10.0, 10.0, 10.0]), np.zeros(6)]
    for cls in (LQRPolicy, MPCPolicy):
        env = gym.make(HOVER, params="crazyflie21", target=(0.0, 0.0, 0.0))
        policy = cls(env)
        obs, _ = env.reset(seed=0, options={"state": start})
        states = []
        for _ in range(700):
            action, _ = policy.predict(obs)
            obs, _, terminated, _, info = env.step(action)
            assert not terminated, cls.__name__
            states.append(info["state"])
        after = np.array(states)[500:]
        assert np.abs(after[:, 0:3]).max() < 0.01, cls.__name__
        assert np.degrees(np.abs(after[:, 3:6])).max() < 0.1
        assert np.abs(after[-1, 0:3]).max() < 1e-3


def test_the_mpc_is_the_lqr_where_no_constraint_binds_with_the_lag():
    MPCPolicy = _osqp()
    env = gym.make_vec(HOVER, num_envs=4, params="crazyflie21")
    mpc = MPCPolicy(env)
    assert mpc.model.num_states == 16
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (4, 16)) * np.r_[np.repeat([0.02, 0.01, 0.02, 0.02], 3), np.full(4, 5.0)]
    U = mpc.plan(x, np.tile(mpc.model.hover_wrench, (4, 1)))
    assert mpc.qp_solves == 0
    np.testing.assert_allclose(U[:, :4], -x @ mpc.K.T, rtol=1e-8, atol=1e-12)


def test_lqr_and_mpc_beat_the_cascade_on_the_crazyflies_hover_suite_episodes():
    MPCPolicy = _osqp()
    from quadenv.baselines.policies import HoverCascadePolicy
    from quadenv.train.benchmark import episode_metrics, run_batch

    rms = {}
    for name, cls in (("cascade", HoverCascadePolicy), ("lqr", LQRPolicy), ("mpc", MPCPolicy)):
        env = gym.make_vec(HOVER, num_envs=10, params="crazyflie21")
        record = run_batch(env, cls(env), 100000)
        metrics = episode_metrics(record, dt=env.dt, time_limit=1000, radius=0.1, window=1.0)
        assert metrics["crash_rate"] == 0.0 and metrics["success_rate"] == 1.0, name
        assert metrics["final_error_mean"] < 1e-6, name
        rms[name] = metrics["rms_error_mean"]
    assert rms["lqr"] < 0.8 * rms["cascade"]
    assert rms["mpc"] < 0.8 * rms["cascade"]


def test_the_shipped_weights_are_the_committed_sweeps_choice():
    # docs/results/lqr_crazyflie21.json, the output of benchmarks/lqr_crazyflie21.py
    result = json.loads(RESULT.read_text())
    assert result["sweep_best"] == dataclasses.asdict(CRAZYFLIE21_WEIGHTS) == result["shipped"]
    margin = result["sweep"][-1]
    assert margin["best_weights"] == result["sweep_best"]
    assert margin["best"]["crashed"] == 0 and not any(margin["best"]["crashed_at_margin"].values())


def test_docs_quote_the_committed_crazyflie_figures():
    # docs/baselines.md's Crazyflie tables and figures, formatted from the committed result
    result = json.loads(RESULT.read_text())
    doc = re.sub(r"\s+", " ", (ROOT / "docs" / "baselines.md").read_text())
    rows = {
        "hover": "hover: RMS error [m]",
        "hover_wind": "hover, wind, gusts, noise",
        "hover_heavy": "hover, vehicle 20 % heavier",
        "hover_light": "hover, vehicle 20 % lighter",
    }
    phrases = []
    for suite, label in rows.items():
        rms = [result["benchmark"][suite][p]["rms_error_mean"] for p in ("cascade", "lqr", "mpc")]
        phrases.append(f"| {label} | " + " | ".join(f"{v:.3f}" for v in rms) + " |")
    settling = [result["benchmark"]["hover"][p]["settling_time_mean"] for p in ("cascade", "lqr", "mpc")]
    phrases.append("| hover: settling time [s] | " + " | ".join(f"{v:.2f}" for v in settling) + " |")
    s4 = result["section4"]

    def sci(x):  # 3.8e-8, as the docs write it
        mantissa, exponent = f"{x:.1e}".split("e")
        return f"{mantissa}e{int(exponent)}"

    phrases += [
        f"after {s4['lqr']['within_1cm_from_s']:.2f} and {s4['mpc']['within_1cm_from_s']:.2f} s",
        f"(the cascade after {s4['cascade']['within_1cm_from_s']:.2f} s)",
        f"within {sci(s4['lqr']['max_position_error_after_5s'])} and"
        f" {sci(s4['mpc']['max_position_error_after_5s'])} m",
        f"level within {sci(s4['lqr']['max_angle_after_5s_deg'])} and"
        f" {sci(s4['mpc']['max_angle_after_5s_deg'])} degrees",
    ]
    rigid = result["references"]["Table 1's weights, 12-state model"]
    lagged = result["references"]["shipped weights, lagged model"]
    phrases += [
        f"crashes {rigid['crashed']} of the 100 episodes",
        f"(mean RMS error {rigid['rms']:.3f} m)",
        f"against {lagged['rms']:.3f} m and none crashing",
    ]
    margin = result["sweep"][-1]["best"]
    phrases.append(f"| 14, 0.126, 10 | {margin['rms']:.4f} |")
    assert [p for p in phrases if p not in doc] == []
