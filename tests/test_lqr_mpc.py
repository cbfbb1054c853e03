"""The LQR and MPC baselines: the linearisation is the env's step, the gain stabilises, hover is
held exactly, the MPC is the LQR where no constraint binds and keeps the constraints it states,
and both fly the hover suite better than the PD cascade.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("scipy")

import quadenv  # noqa: F401  (registers the environments)
from quadenv.baselines.lqr import LQRPolicy, LQRWeights, hover_model, lqr_gain
from quadenv.baselines.policies import HoverCascadePolicy, estimate
from quadenv.sim.actions import ACTION_MODES, encode_wrench
from quadenv.sim.params import QuadParams

HOVER, CHECKPOINT, TRACK = "quadenv/Hover-v0", "quadenv/Checkpoint-v0", "quadenv/Track-v0"
TARGET = np.array([0.0, 0.0, 1.0])


def _osqp():
    pytest.importorskip("osqp")
    from quadenv.baselines.mpc import MPCPolicy

    return MPCPolicy


def _env_step(env, states, actions):
    """The env's states after one step from ``states`` (K, 12) with ``thrust_torque`` actions
    (K, 4), float64 throughout."""
    obs, info = env.reset(options={"state": states})
    _, _, _, _, info = env.step(np.ascontiguousarray(actions, dtype=np.float64))
    return info["state"]


@pytest.mark.parametrize(("substeps", "integrator"), [(1, "rk4"), (3, "rk4"), (2, "euler")])
def test_linearisation_is_the_envs_step(substeps, integrator):
    params = QuadParams()
    model = hover_model(params, 0.01, substeps, integrator)
    env = gym.make_vec(HOVER, num_envs=32, substeps=substeps, integrator=integrator)
    hover = np.concatenate([TARGET, np.zeros(9)])
    a_hover = np.zeros(4)  # the thrust_torque action of the hover wrench, in float64
    t_min, t_max = params.min_thrust, params.max_thrust
    a_hover[0] = 2.0 * (params.m * params.g - t_min) / (t_max - t_min) - 1.0
    h = 1e-5
    # 12 state and 4 input directions, each stepped at +h and -h: 32 envs in one step
    states = np.tile(hover, (32, 1))
    actions = np.tile(a_hover, (32, 1))
    for j in range(12):
        states[2 * j, j] += h
        states[2 * j + 1, j] -= h
    for j in range(4):
        actions[24 + 2 * j, j] += h
        actions[25 + 2 * j, j] -= h
    after = _env_step(env, states, actions)
    A_fd = ((after[0:24:2] - after[1:24:2]) / (2 * h)).T
    B_fd = ((after[24::2] - after[25::2]) / (2 * h)).T
    np.testing.assert_allclose(model.A, A_fd, atol=1e-8)
    np.testing.assert_allclose(model.B, B_fd, atol=1e-8)
    # and hover is the equilibrium of the env's step
    after = _env_step(env, np.tile(hover, (32, 1)), np.tile(a_hover, (32, 1)))
    np.testing.assert_allclose(after, np.tile(hover, (32, 1)), atol=1e-15)


@pytest.mark.parametrize(
    "weights", [LQRWeights(), LQRWeights(position=1000.0, torque=0.01), LQRWeights(velocity=0.0)]
)
def test_lqr_gain_stabilises_the_model(weights):
    model = hover_model(QuadParams(), 0.01)
    K, P = lqr_gain(model, weights.Q, weights.R)
    eigenvalues = np.linalg.eigvals(model.A - model.B @ K)
    assert np.abs(eigenvalues).max() < 1.0
    # the open loop is not stable (the position and attitude integrate): the gain does the work
    assert np.abs(np.linalg.eigvals(model.A)).max() >= 1.0
    assert np.all(np.linalg.eigvalsh(P) > 0.0)


def _hover_observation(env):
    obs, _ = env.reset(options={"state": np.concatenate([TARGET, np.zeros(9)])})
    return obs


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_lqr_holds_hover_exactly(mode):
    env = gym.make(HOVER, action_mode=mode)
    obs = _hover_observation(env)
    policy = LQRPolicy(env)
    action, _ = policy.predict(obs)
    params = env.unwrapped.params
    hover = np.array([params.m * params.g, 0.0, 0.0, 0.0])
    expected = encode_wrench(hover, mode, params, env.unwrapped.rate_loop, np.zeros(3))
    np.testing.assert_array_equal(action, expected)


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_lqr_and_mpc_fly_every_action_mode_on_single_envs(mode):
    MPCPolicy = _osqp()
    for cls in (LQRPolicy, MPCPolicy):
        env = gym.make(HOVER, action_mode=mode)
        policy = cls(env)
        obs, _ = env.reset(seed=3)
        for _ in range(400):
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            assert not (terminated or truncated)
        state = info["state"]
        assert np.abs(state[0:3] - TARGET).max() < 0.01, (cls.__name__, state)
        assert np.abs(state[3:6]).max() < np.radians(0.5)


def test_mpc_is_the_lqr_where_no_constraint_binds():
    MPCPolicy = _osqp()
    env = gym.make_vec(HOVER, num_envs=4)
    mpc = MPCPolicy(env, horizon=15)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (4, 12)) * np.repeat([0.02, 0.01, 0.02, 0.02], 3)
    ff = np.tile(mpc.model.hover_wrench, (4, 1))
    low, high = mpc.bounds(x, ff)
    U = mpc.plan(x, ff)
    assert mpc.qp_solves == 0  # inactive: the unconstrained optimum is the plan
    # the horizon problem's unconstrained optimum, from its normal equations
    np.testing.assert_allclose(U, -np.linalg.solve(mpc.H, mpc.F @ x.T).T, rtol=1e-10, atol=1e-12)
    # with the Riccati solution as terminal cost its first input is the LQR's
    np.testing.assert_allclose(U[:, :4], -x @ mpc.K.T, rtol=1e-8, atol=1e-12)
    # and the QP solver finds the same where it is asked
    for i in range(4):
        solved = mpc.solve_qp(i, x[i], low[i], high[i])
        np.testing.assert_allclose(solved[: U.shape[1]], U[i], atol=1e-5)
        np.testing.assert_allclose(solved[U.shape[1] :], 0.0, atol=1e-6)  # no slack


def test_mpc_keeps_the_constraints_it_states():
    MPCPolicy = _osqp()
    from quadenv.sim.rotors import mixer_inverse

    env = gym.make_vec(HOVER, num_envs=8, action_mode="thrust_rates")
    weights = LQRWeights(position=300.0, thrust=0.1, torque=0.1)  # aggressive: the limits bind
    mpc = MPCPolicy(env, weights=weights, horizon=10, tilt_max_deg=15.0)
    assert mpc.rate_limit
    params, rate_loop, N = env.params, env.rate_loop, mpc.horizon
    model = hover_model(params, env.dt)
    obs, info = env.reset(seed=0)
    for _ in range(200):
        x0 = mpc.error_state(estimate(obs, mpc.observation_layout, mpc.evaluation))[0]
        action, _ = mpc.predict(obs)
        U = mpc.last_plan[0]  # (N_env, N, 4)
        # the rotor box, hard: the planned wrenches' squared rotor speeds (Eq. 24)
        squares = mixer_inverse(model.wrench(U).reshape(-1, 4), params)
        assert squares.min() >= params.omega_min**2 - 1e-4 * params.omega_max**2
        assert squares.max() <= params.omega_max**2 * (1 + 1e-4)
        # the tilt and rate set-point limits, soft: kept but for the slack the plan reports
        x, states = x0, []
        for k in range(N):
            states.append(x)
            x = x @ model.A.T + U[:, k] @ model.B.T
        states.append(x)
        X = np.stack(states, axis=1)  # x_0 .. x_N
        slack = mpc.last_slack
        tilt_slack = slack[:, : 2 * N].reshape(-1, N, 2)
        assert np.all(np.abs(X[:, 1:, 3:5]) <= mpc.tilt_max + tilt_slack + 1e-4)
        command = X[:, :-1, 9:12] + U[:, :, 1:] * model.input_scale[1:] / (
            params.inertia * np.asarray(rate_loop.gain)
        )
        rate_slack = slack[:, 2 * N :].reshape(-1, N, 3)
        assert np.all(np.abs(command) <= np.asarray(rate_loop.rate_max) + rate_slack + 1e-4)
        obs, _, terminated, truncated, info = env.step(action)
        assert not terminated.any()
    assert mpc.qp_solves > 0


def test_lqr_and_mpc_beat_the_cascade_on_hover_suite_episodes():
    MPCPolicy = _osqp()
    from quadenv.train.benchmark import episode_metrics, run_batch

    rms = {}
    for name, cls in (("cascade", HoverCascadePolicy), ("lqr", LQRPolicy), ("mpc", MPCPolicy)):
        env = gym.make_vec(HOVER, num_envs=10)
        record = run_batch(env, cls(env), 100000)
        metrics = episode_metrics(record, dt=env.dt, time_limit=1000, radius=0.1, window=1.0)
        assert metrics["crash_rate"] == 0.0
        rms[name] = metrics["rms_error_mean"]
    assert rms["lqr"] < 0.9 * rms["cascade"]
    assert rms["mpc"] < 0.9 * rms["cascade"]


@pytest.mark.parametrize("env_id", [CHECKPOINT, TRACK])
def test_lqr_and_mpc_on_checkpoint_and_track(env_id):
    MPCPolicy = _osqp()
    for cls in (LQRPolicy, MPCPolicy):
        env = gym.make_vec(env_id, num_envs=4)
        policy = cls(env)
        obs, info = env.reset(seed=0)
        for _ in range(300):
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            assert not terminated.any()


@pytest.mark.parametrize(("module", "name"), [("scipy", "LQRPolicy"), ("osqp", "MPCPolicy")])
def test_a_missing_extra_names_it(monkeypatch, module, name):
    from quadenv import baselines

    env = gym.make(HOVER)
    monkeypatch.setitem(sys.modules, module, None)  # import raises ModuleNotFoundError
    for key in [k for k in sys.modules if k.startswith(f"{module}.")]:
        monkeypatch.setitem(sys.modules, key, None)
    with pytest.raises(ModuleNotFoundError, match=r'pip install "quadenv\[optimal\]"'):
        getattr(baselines, name)(env)
