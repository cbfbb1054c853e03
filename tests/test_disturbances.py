"""Every disturbance changes the dynamics as documented; all are off by default."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv import QuadParams
from quadenv.sim.actions import encode_rotor_speeds
from quadenv.sim.disturbances import Disturbances

P = QuadParams()
DT = 0.01


def at_target_env(**kwargs):
    env = gym.make("quadenv/Hover-v0", action_mode="rotor_speeds", **kwargs)
    state = np.zeros(12)
    state[0:3] = env.unwrapped.task.target
    env.reset(seed=0, options={"state": state})
    return env


def hover_rotors():
    return encode_rotor_speeds(np.full(4, P.hover_omega), P)


def test_default_env_has_no_disturbance():
    d = Disturbances()
    assert not d.has_wind and not d.randomises and d.observation_noise_std == 0 and d.motor_tau is None
    env = gym.make("quadenv/Hover-v0").unwrapped
    assert env.vehicle_params == env.params == QuadParams()


def test_constant_wind_force_accelerates_hovering_vehicle_by_f_over_m():
    wind = 2.0  # m/s along x: the drag of Eq. 21 on the air-relative velocity, F = Ax * wind
    env = at_target_env(disturbances={"wind_velocity": (wind, 0.0, 0.0)})
    action = hover_rotors()
    omega = env.unwrapped.params.omega_min + (action.astype(np.float64) + 1) / 2 * 880.0
    _, _, _, _, info = env.step(action)
    force = P.Ax * wind
    np.testing.assert_allclose(info["wind_force"], [force, 0.0, 0.0])
    # x_dot after one step: F/m dt, less the drag that builds up with the speed (second order)
    expected = force / P.m * DT * (1 - P.Ax / P.m * DT / 2)
    assert info["state"][6] == pytest.approx(expected, rel=1e-4)
    # the float32 hover action is within rounding of hover: no vertical drift to speak of
    assert abs(info["state"][8]) < 1e-5
    assert np.all(np.isclose(info["rotor_speeds"], omega))


def test_wind_drives_vehicle_to_air_speed():
    """With constant thrust vector and wind, drag makes the vehicle drift at the wind speed."""
    env = at_target_env(disturbances={"wind_velocity": (0.0, 0.5, 0.0)}, arena_half_extent=50.0)
    for _ in range(1000):  # 10 s = 5.3 time constants m / Ay
        _, _, _, _, info = env.step(hover_rotors())
    assert info["state"][7] == pytest.approx(0.5 * (1 - np.exp(-P.Ay / P.m * 10.0)), rel=1e-3)


def test_gusts_are_the_documented_ornstein_uhlenbeck_process():
    std, tau = 0.8, 0.5
    env = at_target_env(disturbances={"gust_std": std, "gust_timescale": tau}, arena_half_extent=1e6)
    forces = []
    for _ in range(20000):
        _, _, terminated, _, info = env.step(hover_rotors())
        forces.append(info["wind_force"])
    air = np.array(forces) / P.Ax  # the gust velocity
    assert air.std(axis=0) == pytest.approx(np.full(3, std), rel=0.1)
    lag = np.mean([np.corrcoef(air[:-1, j], air[1:, j])[0, 1] for j in range(3)])
    assert lag == pytest.approx(np.exp(-DT / tau), abs=0.01)
    lag25 = np.mean([np.corrcoef(air[:-25, j], air[25:, j])[0, 1] for j in range(3)])
    assert lag25 == pytest.approx(np.exp(-25 * DT / tau), abs=0.08)


def test_observation_noise_has_the_configured_spread():
    std = 0.05
    noisy = gym.make("quadenv/Checkpoint-v0", disturbances={"observation_noise_std": std})
    clean = gym.make("quadenv/Checkpoint-v0")
    layout = noisy.unwrapped.observation_layout
    diffs = []
    for seed in range(300):
        a, _ = noisy.reset(seed=seed)
        clean_obs, _ = clean.reset(seed=seed)
        # the noise draws come after the start draws, so both envs start in the same state
        diffs.append(a - clean_obs)
    diffs = np.array(diffs)
    progress = layout["checkpoint_progress"]
    physical = np.delete(diffs, np.arange(progress.start, progress.stop), axis=1)
    assert physical.std() == pytest.approx(std, rel=0.05)
    assert abs(physical.mean()) < 0.005
    assert np.all(diffs[:, progress] == 0.0)


def test_observation_noise_is_numpys_float32_normals_times_the_std():
    # the reset's noise comes right after the start's draws: from the clean env's generator there,
    # numpy's float32 normals times the std (float32) give the noisy observation exactly
    std = 0.05
    noisy = gym.make("quadenv/Checkpoint-v0", disturbances={"observation_noise_std": std})
    clean = gym.make("quadenv/Checkpoint-v0")
    entries = noisy.unwrapped.task.observation_entries(False)
    mask = np.repeat([e.noisy for e in entries], [e.size for e in entries])
    assert not mask.all()  # checkpoint_progress is not measured
    for seed in range(5):
        obs, _ = noisy.reset(seed=seed)
        clean_obs, _ = clean.reset(seed=seed)
        z = clean.unwrapped.np_random.standard_normal(obs.size, dtype=np.float32)
        np.testing.assert_array_equal(obs, clean_obs + np.where(mask, np.float32(std) * z, 0))


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("quadenv/Track-v0", {}),  # 33 entries: a half buffered from one step to the next
        ("quadenv/Hover-v0", {"include_last_action": True}),  # masked: last_action
        ("quadenv/Checkpoint-v0", {"layout": "random"}),  # masked, the course drawn in the kernel
    ],
)
def test_the_vector_envs_noise_is_the_single_envs(env_id, kwargs):
    # the kernel draws the noise (two entries from each 64-bit output) between the gusts' double
    # normals and the autoresets' starts, for the single envs as for the vector env
    d = {"observation_noise_std": 0.02, "gust_std": 0.3}
    n = 3
    venv = gym.make_vec(env_id, num_envs=n, disturbances=d, max_episode_steps=7, **kwargs)
    singles = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, disturbances=d, max_episode_steps=7, **kwargs)] * n,
        autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP,
    )
    np.testing.assert_array_equal(venv.reset(seed=3)[0], singles.reset(seed=3)[0])
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (30, n, 4)).astype(np.float32)
    for action in actions:
        np.testing.assert_array_equal(venv.step(action)[0], singles.step(action)[0])


def test_motor_lag_is_first_order_with_its_time_constant():
    tau = 0.05
    env = at_target_env(disturbances={"motor_tau": tau})
    assert env.unwrapped.vehicle_params.motor_tau == tau
    target = np.full(4, 1.0, dtype=np.float32)  # all rotors to omega_max
    speeds = []
    for _ in range(10):
        speeds.append(env.step(target)[4]["rotor_speeds"][0])
    t = DT * np.arange(1, 11)
    expected = P.omega_max + (P.hover_omega - P.omega_max) * np.exp(-t / tau)
    np.testing.assert_allclose(speeds, expected, rtol=1e-12)


def test_motor_lag_delays_the_response_of_the_vehicle():
    fast = at_target_env()
    slow = at_target_env(disturbances={"motor_tau": 0.1})
    up = np.full(4, 0.8, dtype=np.float32)
    vz_fast = fast.step(up)[4]["state"][8]
    vz_slow = slow.step(up)[4]["state"][8]
    assert 0 < vz_slow < 0.5 * vz_fast


def test_domain_randomisation_redraws_parameters_within_range_each_episode():
    f = 0.2
    env = gym.make(
        "quadenv/Hover-v0",
        disturbances={"mass_range": f, "inertia_range": f, "k_range": f, "b_range": f},
    )
    draws = []
    for seed in range(200):
        env.reset(seed=seed)
        v = env.unwrapped.vehicle_params
        draws.append([v.m / P.m, v.Ixx / P.Ixx, v.Izz / P.Izz, v.k / P.k, v.b / P.b])
    draws = np.array(draws)
    assert np.all(np.abs(draws - 1) <= f) and np.all(np.abs(draws - 1).max(axis=0) > 0.9 * f)
    np.testing.assert_allclose(draws[:, 1], draws[:, 2])  # one inertia factor keeps Ixx = Iyy
    assert np.std(draws[:, 0]) > 0.05
    # the controller side keeps the nominal vehicle
    assert env.unwrapped.params == QuadParams()


def test_randomised_mass_changes_the_hover_balance():
    env = gym.make("quadenv/Hover-v0", action_mode="rotor_speeds", disturbances={"mass_range": 0.3})
    for seed in range(5):
        state = np.zeros(12)
        state[0:3] = env.unwrapped.task.target
        env.reset(seed=seed, options={"state": state})
        m = env.unwrapped.vehicle_params.m
        _, _, _, _, info = env.step(hover_rotors())
        # nominal hover thrust m_nominal g on a vehicle of mass m: az = g (m_nominal / m - 1),
        # less the drag that builds up over the step
        expected = P.g * (P.m / m - 1) * (1 - P.Az / m * DT / 2)
        assert info["state"][8] / DT == pytest.approx(expected, rel=1e-4, abs=1e-5)


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"gust_std": -1.0}, "gust_std"),
        ({"gust_timescale": 0.0}, "gust_timescale"),
        ({"wind_velocity": (1.0, 2.0)}, "wind_velocity"),
        ({"observation_noise_std": float("nan")}, "observation_noise_std"),
        ({"k_range": 0.95}, "k_range"),
        ({"motor_tau": -0.1}, "motor_tau"),
        ({"windspeed": 1.0}, "windspeed"),
    ],
)
def test_bad_disturbances_raise(values, match):
    with pytest.raises(ValueError, match=match):
        Disturbances.from_dict(values)


def test_disturbances_from_yaml(tmp_path):
    pytest.importorskip("yaml")
    from quadenv.config import load_yaml

    path = tmp_path / "windy.yaml"
    path.write_text("wind_velocity: [1.0, 0.0, 0.0]\ngust_std: 0.3\n")
    d = Disturbances.from_dict(load_yaml(path))
    assert d.wind_velocity == (1.0, 0.0, 0.0) and d.gust_std == 0.3
    path.write_text("wind_velocity: [1.0, 0.0, 0.0]\ngust: 0.3\n")
    with pytest.raises(ValueError, match="gust"):
        Disturbances.from_dict(load_yaml(path))
