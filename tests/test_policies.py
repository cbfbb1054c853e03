"""The baselines as policies on the environments: SB3's interface, every action mode, single and
vector envs, observations only.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401  (registers the environments)
from quadenv.baselines.policies import (
    CheckpointTrackerPolicy,
    HoverCascadePolicy,
    PDStabiliserPolicy,
    env_spec,
    euler_from_rotation,
)
from quadenv.sim.actions import ACTION_MODES
from quadenv.sim.dynamics import rotation_matrix

HOVER, CHECKPOINT = "quadenv/Hover-v0", "quadenv/Checkpoint-v0"
WIND = {"wind_velocity": (1.0, 0.5, 0.0), "gust_std": 0.5}


def run_episode(env, policy, seed=0, steps=None, options=None):
    obs, info = env.reset(seed=seed, options=options)
    first = info
    for k in range(steps or 10**6):
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return first, info, k + 1, terminated


def test_euler_from_rotation_is_exact():
    rng = np.random.default_rng(0)
    eta = np.stack([rng.uniform(-3, 3, 100), rng.uniform(-1.5, 1.5, 100), rng.uniform(-3, 3, 100)], -1)
    R = rotation_matrix(eta).reshape(100, 9)
    np.testing.assert_allclose(euler_from_rotation(R), eta, atol=1e-9)


def test_env_spec_from_every_kind_of_env():
    single = gym.make(CHECKPOINT, action_mode="thrust_rates")
    native = gym.make_vec(CHECKPOINT, num_envs=2, action_mode="thrust_rates")
    sync = gym.make_vec(CHECKPOINT, num_envs=2, vectorization_mode="sync", action_mode="thrust_rates")
    specs = [env_spec(e) for e in (single, native, sync)]
    for spec in specs:
        assert spec["action_mode"] == "thrust_rates"
        assert spec["dt"] == pytest.approx(0.01)
        assert spec["observation_layout"] == specs[0]["observation_layout"]
        assert spec["params"] == specs[0]["params"]
    with pytest.raises(ValueError, match="params"):
        env_spec(object())


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_hover_cascade_holds_the_target(mode):
    env = gym.make(HOVER, action_mode=mode)
    policy = HoverCascadePolicy(env)
    for seed in (0, 1):
        first, info, steps, terminated = run_episode(env, policy, seed=seed, steps=500)
        assert not terminated and steps == 500
        target = env.unwrapped.observation_layout["target_error"]
        start_error = np.linalg.norm(first["state"][0:3] - (0.0, 0.0, 1.0))
        assert start_error > 0.05  # the start was perturbed
        # after 5 s: within 2 cm of the target, level, still
        state = info["state"]
        assert np.abs(state[0:3] - (0.0, 0.0, 1.0)).max() < 0.02, target
        assert np.abs(state[3:6]).max() < np.radians(1.0)
        assert np.abs(state[6:9]).max() < 0.05


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_pd_stabiliser_holds_altitude_and_attitude_only(mode):
    env = gym.make(HOVER, action_mode=mode)
    _, info, steps, terminated = run_episode(env, PDStabiliserPolicy(env), seed=3, steps=600)
    state = info["state"]
    assert not terminated
    assert abs(state[2] - 1.0) < 0.05
    assert np.abs(state[3:6]).max() < np.radians(0.5)
    # x and y are not controlled: whatever velocity the start had, the drag alone slows it
    assert np.abs(state[6:8]).max() < 0.1


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_checkpoint_tracker_completes_the_default_course(mode):
    env = gym.make(CHECKPOINT, action_mode=mode)
    _, info, steps, terminated = run_episode(env, CheckpointTrackerPolicy(env), seed=0)
    assert terminated and info["is_success"]
    assert steps * env.unwrapped.dt < 15.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_checkpoint_tracker_completes_the_course_in_wind(seed):
    env = gym.make(CHECKPOINT, disturbances=WIND)
    _, info, _, terminated = run_episode(env, CheckpointTrackerPolicy(env), seed=seed)
    assert terminated and info["is_success"]


def test_hover_cascade_beats_the_stabiliser_in_wind():
    env = gym.make(HOVER, disturbances=WIND)
    drift = {}
    for cls in (HoverCascadePolicy, PDStabiliserPolicy):
        _, info, steps, _ = run_episode(env, cls(env), seed=4, steps=500)
        drift[cls.__name__] = np.linalg.norm(info["state"][0:2])
    assert drift["HoverCascadePolicy"] < 0.15 < drift["PDStabiliserPolicy"]


def test_predict_interface():
    env = gym.make(CHECKPOINT)
    policy = CheckpointTrackerPolicy(env)
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, state="kept", deterministic=True)
    assert action.shape == (4,) and action.dtype == np.float32
    assert np.all(np.abs(action) <= 1.0)
    assert state == "kept"
    assert env.action_space.contains(action)
    with pytest.raises(ValueError, match="observation"):
        policy.predict(obs[:-1])
    with pytest.raises(ValueError, match="episode_start"):
        policy.predict(np.stack([obs, obs]), episode_start=np.array([True]))
    with pytest.raises(ValueError, match="observation_layout"):
        HoverCascadePolicy(dt=0.01)
    with pytest.raises(ValueError, match="action_mod"):
        HoverCascadePolicy(env, action_mod="rotor_speeds")
    with pytest.raises(ValueError, match="gains"):
        HoverCascadePolicy(env, gains="table3")


def test_policy_from_the_spec_alone_acts_like_the_one_from_the_env():
    # Nothing but the configuration and the observation goes in: no hidden env state is read.
    env = gym.make(CHECKPOINT, action_mode="rotor_speeds")
    spec = env_spec(env)
    a, b = CheckpointTrackerPolicy(env), CheckpointTrackerPolicy(**spec)
    obs, _ = env.reset(seed=5)
    for _ in range(200):
        action_a, _ = a.predict(obs)
        action_b, _ = b.predict(obs.copy())
        np.testing.assert_array_equal(action_a, action_b)
        obs, *_ = env.step(action_a)


@pytest.mark.parametrize("cls", [HoverCascadePolicy, CheckpointTrackerPolicy, PDStabiliserPolicy])
def test_a_batch_acts_like_single_policies(cls):
    env_id = CHECKPOINT if cls is CheckpointTrackerPolicy else HOVER
    envs = [gym.make(env_id, action_mode="thrust_rates") for _ in range(3)]
    batch = cls(envs[0])
    singles = [cls(e) for e in envs]
    obs = [e.reset(seed=10 + i)[0] for i, e in enumerate(envs)]
    for _ in range(150):
        actions, _ = batch.predict(np.stack(obs))
        for i, (e, p) in enumerate(zip(envs, singles)):
            single, _ = p.predict(obs[i])
            np.testing.assert_allclose(actions[i], single, atol=1e-6)
            obs[i] = e.step(actions[i])[0]


def test_native_vector_env_over_several_episodes():
    venv = gym.make_vec(CHECKPOINT, num_envs=4, disturbances=WIND)
    policy = CheckpointTrackerPolicy(venv)
    obs, _ = venv.reset(seed=0)
    successes = np.zeros(4, dtype=int)
    episode_start = np.ones(4, dtype=bool)
    done = np.zeros(4, dtype=bool)
    for _ in range(2 * 1300):
        actions, _ = policy.predict(obs, episode_start=episode_start)
        obs, _, terminated, truncated, info = venv.step(actions)
        successes += terminated & info["is_success"]
        # NEXT_STEP autoreset: the step after an episode's last one returns the next one's first
        # observation (and ignores the action)
        episode_start, done = done, terminated | truncated
    assert np.all(successes >= 2)


def test_sb3_evaluate_policy():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.evaluation import evaluate_policy

    from quadenv.train.sb3_vec_env import QuadSB3VecEnv

    venv = QuadSB3VecEnv(CHECKPOINT, num_envs=4, seed=0, disturbances=WIND)
    successes = []

    def callback(local, _globals):
        info = local["info"]
        if local["done"]:
            successes.append(info.get("is_success", False))

    with pytest.warns(UserWarning, match="Monitor"):
        rewards, lengths = evaluate_policy(
            CheckpointTrackerPolicy(venv), venv, n_eval_episodes=4, return_episode_rewards=True,
            callback=callback,
        )  # fmt: skip
    assert len(lengths) == 4 and all(successes) and len(successes) >= 4
    assert max(lengths) < 1500
