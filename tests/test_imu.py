"""The IMU-like observation (``observation_mode="imu"``) and the gyro bias: the attitude is the
quaternion of R_IB by a formula independent of the code's, the rates are the true rates plus a
bias constant through an episode and drawn N(0, gyro_bias_std^2) per episode and axis, the rest
of the observation is the state observation's, and switching either on leaves every other random
number as it was."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv.sim.dynamics import quaternion_from_euler, rotation_matrix
from quadenv.tasks.base import BODY_ENTRIES, IMU_ENTRIES
from quadenv.tasks.hover import HoverTask

TASKS = ["quadenv/Hover-v0", "quadenv/Checkpoint-v0", "quadenv/Track-v0"]
T = 60


def hamilton(a, b):
    """The quaternion product a b, (w, x, y, z) each."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def zyx_quaternion(phi, theta, psi):
    """R_z(psi) R_y(theta) R_x(phi) as the product of the three axis quaternions, w >= 0."""
    qx = np.array([np.cos(phi / 2), np.sin(phi / 2), 0.0, 0.0])
    qy = np.array([np.cos(theta / 2), 0.0, np.sin(theta / 2), 0.0])
    qz = np.array([np.cos(psi / 2), 0.0, 0.0, np.sin(psi / 2)])
    q = hamilton(hamilton(qz, qy), qx)
    return q if q[0] >= 0 else -q


def rotate(q, v):
    """v rotated by the unit quaternion q: q (0, v) q*."""
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return hamilton(hamilton(q, np.concatenate([[0.0], v])), conj)[1:]


def test_the_quaternion_is_the_product_of_the_euler_rotations():
    rng = np.random.default_rng(0)
    eta = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], (2000, 3))
    # rotations by close to 180 degrees about each axis: Shepperd's other three branches
    eta = np.vstack([eta, [[3.1, 0.01, 0.02], [0.02, 1.55, 3.1], [0.01, 0.02, 3.1], [3.0, 0.1, 3.1]]])
    q = quaternion_from_euler(eta)
    expected = np.array([zyx_quaternion(*e) for e in eta])
    np.testing.assert_allclose(q, expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert (q[:, 0] >= 0).all()
    R = rotation_matrix(eta)
    v = rng.normal(size=3)
    for k in range(0, len(eta), 97):
        np.testing.assert_allclose(rotate(q[k], v), R[k] @ v, atol=1e-12)


def fly(env_id, seed=5, steps=T, **kwargs):
    """Observations and true states (info["state"]) of one episode flown near hover."""
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    observations, states = [obs], [info["state"]]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(rng.uniform(-0.1, 0.1, 4).astype(np.float32))
        observations.append(obs)
        states.append(info["state"])
        if terminated or truncated:
            break
    layout = env.unwrapped.observation_layout
    env.close()
    return np.array(observations), np.array(states), layout


@pytest.mark.parametrize("env_id", TASKS)
def test_the_imu_observation_is_the_state_observation_with_a_quaternion_and_no_velocity(env_id):
    state_obs, states, state_layout = fly(env_id, include_last_action=True)
    imu_obs, imu_states, layout = fly(env_id, include_last_action=True, observation_mode="imu")
    np.testing.assert_array_equal(imu_states, states)  # the same flight
    assert "velocity" not in layout and "rotation" not in layout and "rates" not in layout
    assert imu_obs.shape[1] == state_obs.shape[1] - 15 + 7
    body = state_layout["velocity"].start
    assert layout["attitude"] == slice(body, body + 4) and layout["gyro"] == slice(body + 4, body + 7)
    # the task's own entries and the last action, unchanged
    np.testing.assert_array_equal(imu_obs[:, :body], state_obs[:, :body])
    np.testing.assert_array_equal(
        imu_obs[:, layout["last_action"]], state_obs[:, state_layout["last_action"]]
    )
    q = np.array([zyx_quaternion(*s[3:6]) for s in states])
    np.testing.assert_allclose(imu_obs[:, layout["attitude"]], q, atol=1e-6)  # float32
    np.testing.assert_allclose(imu_obs[:, layout["gyro"]], states[:, 9:12], atol=1e-6)


@pytest.mark.parametrize("env_id", TASKS)
def test_the_vector_env_gives_the_single_env_s_imu_observations(env_id):
    disturbances = {"gyro_bias_std": 0.02, "observation_noise_std": 0.01}
    kw = {"observation_mode": "imu", "disturbances": disturbances, "max_episode_steps": 50}
    n = 3
    venv = gym.make_vec(env_id, num_envs=n, **kw)
    singles = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, **kw)] * n, autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP
    )
    np.testing.assert_array_equal(venv.reset(seed=11)[0], singles.reset(seed=11)[0])
    # some episodes crash and restart, the others end at the time limit
    for action in np.random.default_rng(0).uniform(-0.6, 0.6, (150, n, 4)).astype(np.float32):
        out_v, out_s = venv.step(action), singles.step(action)
        for got, expected in zip(out_v[:4], out_s[:4]):
            np.testing.assert_array_equal(got, expected)
    venv.close()


def test_the_gyro_bias_is_constant_through_an_episode_and_drawn_per_episode():
    sigma, n = 0.05, 2000
    env = gym.make_vec(
        "quadenv/Hover-v0", num_envs=n, observation_mode="imu", disturbances={"gyro_bias_std": sigma}
    )
    obs, info = env.reset(seed=0)
    gyro = env.unwrapped.observation_layout["gyro"]
    bias = obs[:, gyro] - info["state"][:, 9:12]
    for _ in range(20):
        obs, _, _, _, info = env.step(np.zeros((n, 4), np.float32))
        np.testing.assert_allclose(obs[:, gyro] - info["state"][:, 9:12], bias, atol=1e-6)
    # N(0, sigma^2) per axis: mean and standard deviation within 4 standard errors
    assert np.all(np.abs(bias.mean(axis=0)) < 4 * sigma / np.sqrt(n))
    assert np.all(np.abs(bias.std(axis=0) / sigma - 1) < 4 / np.sqrt(2 * n))
    assert np.abs(np.corrcoef(bias.T) - np.eye(3)).max() < 4 / np.sqrt(n)
    again, info = env.reset()  # new episodes, new biases
    assert np.abs(again[:, gyro] - info["state"][:, 9:12] - bias).min() > 0
    env.close()


def test_the_gyro_bias_reaches_the_rates_of_the_state_observation():
    obs, states, layout = fly("quadenv/Hover-v0", disturbances={"gyro_bias_std": 0.1})
    bias = obs[:, layout["rates"]] - states[:, 9:12]
    np.testing.assert_allclose(bias, np.broadcast_to(bias[0], bias.shape), atol=1e-6)
    assert np.abs(bias[0]).max() > 1e-3
    plain, _, _ = fly("quadenv/Hover-v0")
    rest = np.r_[0 : layout["rates"].start]
    np.testing.assert_array_equal(obs[:, rest], plain[:, rest])


def test_switching_the_imu_and_the_bias_on_leaves_every_other_start_draw_as_it_was():
    # the bias is drawn last at an episode start: the start states, vehicles, gusts and delays
    # keep their numbers (the step's later draws follow it in the stream)
    other = {"mass_range": 0.2, "gust_std": 0.3, "action_delay": (0, 2)}
    base = gym.make_vec("quadenv/Hover-v0", num_envs=64, disturbances=other)
    imu = gym.make_vec(
        "quadenv/Hover-v0",
        num_envs=64,
        observation_mode="imu",
        disturbances={**other, "gyro_bias_std": 0.1},
    )
    _, info_base = base.reset(seed=4)
    _, info_imu = imu.reset(seed=4)
    np.testing.assert_array_equal(info_imu["state"], info_base["state"])
    np.testing.assert_array_equal(imu.unwrapped._batch.gust, base.unwrapped._batch.gust)
    for i in range(64):
        assert imu.unwrapped.env_vehicle_params(i) == base.unwrapped.env_vehicle_params(i)
        assert imu.unwrapped.env_delays(i) == base.unwrapped.env_delays(i)
    base.close()
    imu.close()


def test_the_noise_reaches_each_entry_of_the_imu_observation_once():
    std, n = 0.01, 4000
    clean = gym.make_vec(
        "quadenv/Hover-v0", num_envs=n, observation_mode="imu", include_last_action=True
    )
    noisy = gym.make_vec(
        "quadenv/Hover-v0",
        num_envs=n,
        observation_mode="imu",
        include_last_action=True,
        disturbances={"observation_noise_std": std},
    )
    a, _ = clean.reset(seed=1)
    b, _ = noisy.reset(seed=1)
    layout = noisy.unwrapped.observation_layout
    noise = (b - a)[:, : layout["last_action"].start]
    np.testing.assert_allclose(noise.std(axis=0), std, rtol=4 / np.sqrt(2 * n))
    np.testing.assert_array_equal(b[:, layout["last_action"]], a[:, layout["last_action"]])
    assert np.isinf(noisy.single_observation_space.high[layout["gyro"]]).all()


def test_the_imu_observation_follows_the_observation_delay():
    d = 3
    obs, states, layout = fly(
        "quadenv/Hover-v0", observation_mode="imu", disturbances={"observation_delay": d}
    )
    late = np.vstack([np.repeat(states[:1], d, axis=0), states[:-d]])
    q = np.array([zyx_quaternion(*s[3:6]) for s in late])
    np.testing.assert_allclose(obs[:, layout["attitude"]], q, atol=1e-6)
    np.testing.assert_allclose(obs[:, layout["gyro"]], late[:, 9:12], atol=1e-6)


def test_the_imu_space_and_card_entries():
    env = gym.make("quadenv/Hover-v0", observation_mode="imu")
    space = env.observation_space
    layout = env.unwrapped.observation_layout
    assert space.shape == (3 + 7,)
    assert (space.low[layout["attitude"]] == -1).all() and (space.high[layout["attitude"]] == 1).all()
    assert env.unwrapped.observation_mode == "imu"
    assert [e.name for e in IMU_ENTRIES] == ["attitude", "gyro"]
    obs, _ = env.reset(seed=0)
    assert space.contains(obs)


def test_bad_observation_modes_and_biases_are_refused():
    with pytest.raises(ValueError, match="observation_mode must be one of 'state', 'imu'"):
        gym.make("quadenv/Hover-v0", observation_mode="camera")
    with pytest.raises(ValueError, match="gyro_bias_std"):
        gym.make("quadenv/Hover-v0", disturbances={"gyro_bias_std": -0.1})

    class NoBody(HoverTask):  # a task whose observation does not end with the body entries
        observation = (*BODY_ENTRIES, HoverTask.observation[0])

    with pytest.raises(ValueError, match="observation_mode='imu' replaces the body entries"):
        NoBody().observation_entries(False, "imu")


def test_the_scripted_policies_refuse_the_imu_observation_with_the_reason():
    from quadenv.baselines import HoverCascadePolicy

    env = gym.make("quadenv/Hover-v0", observation_mode="imu")
    with pytest.raises(ValueError, match="observation_mode='imu'"):
        HoverCascadePolicy(env)
