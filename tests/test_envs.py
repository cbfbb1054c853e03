"""The single environments: Gymnasium contract, seeding, episode end, reset options, bad input."""

from __future__ import annotations

import importlib.util
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker

import quadenv
from quadenv import QuadParams
from quadenv.sim.actions import ACTION_MODES, encode_rotor_speeds, encode_thrust_torque

P = QuadParams()


def hover_action(env) -> np.ndarray:
    u = env.unwrapped
    if u.action_mode == "rotor_speeds":
        return encode_rotor_speeds(np.full(4, P.hover_omega), P)
    return encode_thrust_torque([P.hover_thrust, 0, 0, 0], P)


def rollout(env, seed, steps=200, action_seed=0):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-0.2, 0.2, 4).astype(np.float32))
        out.append(np.append(obs, reward))
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_registered_ids():
    assert set(quadenv.ENV_IDS) == {"quadenv/Hover-v0", "quadenv/Checkpoint-v0", "quadenv/Track-v0"}
    assert gym.spec("quadenv/Hover-v0").max_episode_steps == 1000
    assert gym.spec("quadenv/Checkpoint-v0").max_episode_steps == 2000


@pytest.mark.filterwarnings("ignore:.*Box observation space.*")
@pytest.mark.parametrize("env_id", quadenv.ENV_IDS)
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_gymnasium_check_env(env_id, mode):
    env = gym.make(env_id, action_mode=mode)
    check_env(env.unwrapped, skip_render_check=True)
    rendering = gym.make(env_id, action_mode=mode, render_mode="rgb_array").unwrapped
    # check_env makes the env in every declared render mode: "human" needs pygame (and is refused
    # at make without it, tests/test_reliability.py)
    no_window = importlib.util.find_spec("pygame") is None
    check_env(rendering, skip_render_check=no_window)
    if no_window:
        rendering.reset(seed=0)
        env_render_passive_checker(rendering)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id", quadenv.ENV_IDS)
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_sb3_check_env(env_id, mode):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(env_id, action_mode=mode), warn=True)


@pytest.mark.parametrize("env_id", quadenv.ENV_IDS)
def test_same_seed_same_rollout_different_seed_different(env_id):
    a = rollout(gym.make(env_id), seed=7)
    b = rollout(gym.make(env_id), seed=7)
    c = rollout(gym.make(env_id), seed=8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_hover_start_distribution_is_the_documented_one():
    env = gym.make("quadenv/Hover-v0")
    starts = np.array([env.reset(seed=s)[1]["state"] for s in range(300)])
    target = np.array(env.unwrapped.task.target)
    offsets = starts[:, 0:3] - target
    assert np.all(np.abs(offsets) <= 1.0) and np.abs(offsets).max() > 0.9
    assert np.all(np.abs(starts[:, 3:6]) <= np.radians(10.0)) and np.abs(starts[:, 3:6]).max() > 0.16
    assert np.all(np.abs(starts[:, 6:12]) <= 0.1)


def test_observation_layout_matches_state():
    env = gym.make("quadenv/Hover-v0", include_last_action=True)
    obs, info = env.reset(seed=3)
    layout = env.unwrapped.observation_layout
    s = info["state"]
    np.testing.assert_allclose(
        obs[layout["target_error"]], np.array(env.unwrapped.task.target) - s[0:3], atol=1e-6
    )
    np.testing.assert_allclose(obs[layout["velocity"]], s[6:9], atol=1e-6)
    np.testing.assert_allclose(
        obs[layout["rotation"]].reshape(3, 3), quadenv.rotation_matrix(s[3:6]), atol=1e-6
    )
    np.testing.assert_allclose(obs[layout["rates"]], s[9:12], atol=1e-6)
    action = np.array([0.1, -0.2, 0.3, -0.4], dtype=np.float32)
    obs, *_ = env.step(action)
    np.testing.assert_allclose(obs[layout["last_action"]], action, atol=1e-7)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape


def test_reward_is_sum_of_logged_terms():
    env = gym.make("quadenv/Checkpoint-v0")
    env.reset(seed=0)
    for _ in range(20):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert reward == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)


def test_hover_at_rest_on_target_earns_alive_and_proximity_only():
    env = gym.make("quadenv/Hover-v0")
    weights = env.unwrapped.task.reward
    state = np.zeros(12)
    state[0:3] = env.unwrapped.task.target
    env.reset(seed=0, options={"state": state})
    _, reward, terminated, truncated, info = env.step(hover_action(env))
    terms = info["reward_terms"]
    assert terms["alive"] == weights.alive and abs(terms["position"]) < 1e-6
    assert terms["proximity"] == pytest.approx(weights.proximity, abs=1e-9)
    assert abs(terms["effort"]) < 1e-10
    best = weights.alive + weights.proximity  # the most any step can earn
    assert not terminated and not truncated and reward == pytest.approx(best, abs=1e-5)


def test_truncation_at_time_limit_not_termination():
    env = gym.make("quadenv/Hover-v0", max_episode_steps=50)
    state = np.zeros(12)
    state[0:3] = env.unwrapped.task.target
    env.reset(seed=0, options={"state": state})
    for t in range(50):
        _, _, terminated, truncated, _ = env.step(hover_action(env))
        assert not terminated
        assert truncated == (t == 49)


def test_free_fall_ends_out_of_bounds_as_termination():
    env = gym.make("quadenv/Hover-v0", action_mode="rotor_speeds")
    state = np.zeros(12)
    state[0:3] = env.unwrapped.task.target
    env.reset(seed=0, options={"state": state})
    off = -np.ones(4, dtype=np.float32)  # every rotor at omega_min = 0
    for step in range(1, 200):
        _, _, terminated, truncated, info = env.step(off)
        if terminated:
            break
    assert not truncated and info["termination_reason"] == "out_of_bounds"
    # z falls 4 m with drag: t = 0.93 s without drag, a little more with it
    assert 90 <= step <= 100


def test_tilt_termination():
    env = gym.make("quadenv/Hover-v0")
    state = np.zeros(12)
    state[0:3] = env.unwrapped.task.target
    env.reset(seed=0, options={"state": state})
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.array([0.0, 1.0, 0.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert info["termination_reason"] == "tilt"
    s = info["state"]
    assert np.degrees(np.arccos(np.cos(s[3]) * np.cos(s[4]))) > 75.0


def test_non_finite_state_terminates_with_finite_observation():
    env = gym.make("quadenv/Hover-v0", params=QuadParams(m=1e-306))
    env.reset(seed=0)
    obs, reward, terminated, _, info = env.step(np.ones(4, dtype=np.float32))
    assert terminated and info["termination_reason"] == "non_finite"
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)


def test_success_on_last_checkpoint():
    course = np.array([[0.0, 0.0, 1.05], [0.0, 0.0, 1.1]])
    env = gym.make(
        "quadenv/Checkpoint-v0",
        checkpoints=course,
        start={"position": 0.0, "angle_deg": 0.0, "velocity": 0.0, "rate": 0.0},
    )
    obs, info = env.reset(seed=0)
    layout = env.unwrapped.observation_layout
    assert obs[layout["checkpoint_progress"]][0] == 0.0
    np.testing.assert_allclose(obs[layout["next_checkpoint_error"]], [0, 0, 0.1], atol=1e-6)
    climb = encode_thrust_torque([1.3 * P.hover_thrust, 0, 0, 0], P)
    indices = []
    for _ in range(200):
        obs, _reward, terminated, _truncated, info = env.step(climb)
        indices.append(info["checkpoint_index"])
        if terminated:
            break
    assert info["is_success"] and info["termination_reason"] == "success"
    assert info["reward_terms"]["reach"] == 10.0
    assert 1 in indices


def test_reset_options():
    env = gym.make("quadenv/Hover-v0")
    state = np.arange(12) * 0.01
    _, info = env.reset(options={"state": state, "target": (1.0, 2.0, 3.0)})
    np.testing.assert_array_equal(info["state"], state)
    obs, _ = env.reset(options={"target": (1.0, 2.0, 3.0)})
    assert np.all(np.abs(obs[0:3]) <= 1.0)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"targte": (0, 0, 0)})
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": np.zeros(11)})
    with pytest.raises(ValueError, match="target"):
        env.reset(options={"target": (0, np.nan, 0)})
    cp = gym.make("quadenv/Checkpoint-v0")
    course = np.array([[1.0, 0, 1], [1.0, 1, 1], [0, 1, 1], [0, 0, 1], [0.5, 0.5, 2.0]])
    obs, _ = cp.reset(seed=0, options={"checkpoints": course})
    assert cp.unwrapped.observation_layout["checkpoint_progress"] == slice(6, 7)
    with pytest.raises(ValueError, match="checkpoints"):
        cp.reset(options={"checkpoints": np.zeros((3, 2))})


def test_random_layout_draws_from_np_random():
    env = gym.make("quadenv/Checkpoint-v0", layout="random")
    a = env.reset(seed=1)[0]
    b = env.reset(seed=1)[0]
    c = env.reset(seed=2)[0]
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[0:6], c[0:6])


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.array([np.nan, 0, 0, 0]), "finite"),
        (np.array([np.inf, 0, 0, 0]), "finite"),
        (np.zeros(3), "shape"),
        (np.zeros((1, 4)), "shape"),
    ],
)
def test_bad_actions_raise(action, match):
    env = gym.make("quadenv/Hover-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_out_of_range_actions_are_clipped():
    results = []
    for action in ([3.0, -7.0, 1.0, -1.0], [1.0, -1.0, 1.0, -1.0]):
        env = gym.make("quadenv/Hover-v0").unwrapped
        env.reset(seed=0)
        results.append(env.step(np.array(action, dtype=np.float32))[0])
    np.testing.assert_array_equal(results[0], results[1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"action_mode": "rotors"}, "action_mode"),
        ({"dt": 0.0}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"integrator": "rk45"}, "integrator"),
        ({"tilt_limit_deg": 90.0}, "tilt_limit_deg"),
        ({"targett": (0, 0, 1)}, "targett"),
        ({"disturbances": {"wind": 1.0}}, "wind"),
        ({"disturbances": {"mass_range": 1.5}}, "mass_range"),
        ({"params": {"m": -1.0}}, "m"),
        ({"reward": {"alive": -1.0}}, "alive"),
        ({"render_mode": "human3d"}, "render_mode"),
    ],
)
def test_bad_configuration_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quadenv/Hover-v0", **kwargs)


def test_rendering_rgb_array():
    env = gym.make("quadenv/Checkpoint-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (480, 480, 3)
    env.step(env.action_space.sample())
    assert env.unwrapped.metadata["render_fps"] == 100
    assert not np.array_equal(frame, np.zeros_like(frame))


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make("quadenv/Hover-v0", render_mode="rgb_array", max_episode_steps=20)
    env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda _: True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.close()
    assert list(tmp_path.glob("*.mp4"))


def test_pickling_preserves_the_episode():
    env = gym.make("quadenv/Checkpoint-v0", disturbances={"gust_std": 0.5})
    env.reset(seed=4)
    env.step(env.action_space.sample())
    clone = pickle.loads(pickle.dumps(env))
    action = np.array([0.1, 0.0, 0.05, 0.0], dtype=np.float32)
    for _ in range(10):
        a, b = env.step(action), clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]


def test_thrust_rates_mode_tracks_rate_set_point():
    env = gym.make("quadenv/Hover-v0", action_mode="thrust_rates")
    state = np.zeros(12)
    state[0:3] = env.unwrapped.task.target
    env.reset(seed=0, options={"state": state})
    rate_max = env.unwrapped.rate_loop.rate_max
    action = np.array([0.0, 0.0, 0.0, 0.5], dtype=np.float32)  # yaw rate set-point 1.5 rad/s
    for _ in range(60):
        _, _, _, _, info = env.step(action)
    # the yaw loop is a first-order lag of 100 ms: after 0.6 s it is within e^-6 of its set-point
    assert info["state"][11] == pytest.approx(0.5 * rate_max[2], rel=0.01)


def test_dt_must_be_a_number_of_seconds():
    with pytest.raises(ValueError, match="dt"):
        gym.make("quadenv/Hover-v0", dt=True)
    env = gym.make("quadenv/Hover-v0", dt=np.float64(0.02))
    assert env.unwrapped.dt == 0.02 and env.unwrapped.metadata["render_fps"] == 50
    with pytest.raises(ValueError, match="dt"):
        quadenv.step(np.zeros(12), np.full(4, 600.0), True)
    quadenv.step(np.zeros(12), np.full(4, 600.0), np.int64(1))
