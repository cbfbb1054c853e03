"""The error integral (``error_integral=L``): the observation ends with the sum over the episode
of the control period times the observed goal error, each axis clipped to +-L after every
addition and 0 before an episode's first observation; it changes nothing else, the vector env's
rows are the single env's, and integral action on it removes the offset a steady force leaves."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv.sim.rows import MAX_ERROR_INTEGRAL
from quadenv.tasks import HoverTask

T = 60  # steps per episode compared
GOAL_ERROR = {
    "quadenv/Hover-v0": "target_error",
    "quadenv/Checkpoint-v0": "checkpoint_error",
    "quadenv/Track-v0": "position_error",
}


def actions(seed=0, steps=T, scale=0.1):
    return np.random.default_rng(seed).uniform(-scale, scale, (steps, 4)).astype(np.float32)


def expected_integral(errors: np.ndarray, dt: float, limit: float, radius=np.inf) -> np.ndarray:
    """The clipped running sum of dt times each observed goal error within ``radius`` of the goal
    (T + 1, 3), in the step's float64 arithmetic, then as the observation's float32."""
    total, out = np.zeros(3), []
    for error in errors.astype(np.float64):
        near = error[0] ** 2 + error[1] ** 2 + error[2] ** 2 <= radius**2
        total = np.clip(total + (dt if near else 0.0) * error, -limit, limit)
        out.append(total.copy())
    return np.array(out, dtype=np.float32)


@pytest.mark.parametrize("env_id", list(GOAL_ERROR))
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"action_history": 3, "action_mode": "thrust_rates", "error_integral_radius": "median"},
        {"disturbances": {"observation_noise_std": 0.05, "observation_delay": 2}},
        {"observation_mode": "imu", "include_last_action": True},
    ],
    ids=["plain", "history", "noise-delay", "imu"],
)
def test_the_entry_is_the_clipped_sum_of_the_observed_goal_error(env_id, kwargs, fly):
    limit = 0.02  # small enough that the clip shows within the episode
    kwargs = dict(kwargs)  # the parameter's own dict is shared by the env ids' cases
    radius = kwargs.pop("error_integral_radius", None)
    plain, plain_states, plain_layout, _ = fly(actions(), env_id, **kwargs)
    if radius == "median":  # the flight's median distance: it sums over half of the steps
        radius = float(np.median(np.linalg.norm(plain[:, plain_layout[GOAL_ERROR[env_id]]], axis=1)))
        kwargs["error_integral_radius"] = radius
    obs, states, layout, dt = fly(actions(), env_id, error_integral=limit, **kwargs)
    radius = np.inf if radius is None else radius
    base = max(s.stop for s in plain_layout.values())
    assert layout["error_integral"] == slice(base, base + 3) and obs.shape[1] == base + 3
    errors = obs[:, layout[GOAL_ERROR[env_id]]]
    expected = expected_integral(errors, dt, limit, radius)
    np.testing.assert_array_equal(obs[:, base:], expected)
    if radius == np.inf:  # the clip shows within the episode (test_it_sums_only_within_the_radius)
        assert np.any(np.abs(expected) == np.float32(limit)), "the clip was not reached"
    assert np.any((np.abs(expected) > 0) & (np.abs(expected) < limit))
    # it changes nothing else: the flight and the other entries are those without it
    np.testing.assert_array_equal(states, plain_states)
    np.testing.assert_array_equal(obs[:, :base], plain)


def test_it_sums_only_within_the_radius():
    # a start 0.3 m off the target, flown towards it: the sum starts where it comes within 0.15 m
    start = np.zeros(12)
    start[:3] = (0.3, 0.0, 1.0)
    env = gym.make("quadenv/Hover-v0", error_integral=1.0, error_integral_radius=0.15)
    obs, _ = env.reset(seed=0, options={"state": start})
    layout, dt = env.unwrapped.observation_layout, env.unwrapped.dt
    observations = [obs]
    for _ in range(150):
        obs, *_ = env.step(np.array([0.0, 0.0, -0.02, 0.0], dtype=np.float32))
        observations.append(obs)
    observations = np.array(observations)
    errors = observations[:, layout["target_error"]]
    expected = expected_integral(errors, dt, 1.0, 0.15)
    np.testing.assert_array_equal(observations[:, layout["error_integral"]], expected)
    distance = np.linalg.norm(errors, axis=1)
    assert distance[0] > 0.15 and np.any(distance <= 0.15), "the flight did not cross the radius"
    first = np.argmax(distance <= 0.15)  # the first observation within the radius
    assert np.all(expected[:first] == 0.0) and np.all(expected[first] != 0.0)


def test_the_space_bounds_the_integral():
    env = gym.make("quadenv/Hover-v0", error_integral=0.3, disturbances={"observation_noise_std": 0.01})
    entry = env.unwrapped.observation_layout["error_integral"]
    space = env.observation_space
    assert space.shape[0] == entry.stop
    assert np.all(space.low[entry] == np.float32(-0.3)) and np.all(space.high[entry] == np.float32(0.3))
    obs, _ = env.reset(seed=0)
    for action in actions(steps=30):
        obs, *_ = env.step(action)
        assert space.contains(obs)


@pytest.mark.parametrize("env_id", list(GOAL_ERROR))
def test_the_vector_env_is_the_single_env_across_autoresets(env_id):
    # short episodes, so that every env autoresets: its new episode's integral starts at 0
    n, steps = 5, 3 * T
    kw = {"action_mode": "thrust_rates", "error_integral": 0.5, "max_episode_steps": 40}
    sequence = np.random.default_rng(1).uniform(-1.2, 1.2, (steps, n, 4)).astype(np.float32)
    venv = gym.make_vec(env_id, num_envs=n, **kw)
    singles = [gym.make(env_id, **kw) for _ in range(n)]
    vobs, _ = venv.reset(seed=11)
    np.testing.assert_array_equal(
        vobs, np.array([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    )
    layout = venv.unwrapped.observation_layout
    entry, error = layout["error_integral"], layout[GOAL_ERROR[env_id]]
    dt = venv.unwrapped.dt
    pending, starts = [False] * n, 0
    for t in range(steps):
        vobs, *_ = venv.step(sequence[t])
        for i, env in enumerate(singles):
            if pending[i]:  # the next-step autoreset: this step starts the env's new episode
                obs, _ = env.reset()
                pending[i] = False
                starts += 1
                np.testing.assert_array_equal(
                    obs[entry], np.clip(dt * obs[error].astype(np.float64), -0.5, 0.5).astype(np.float32)
                )
            else:
                obs, _, terminated, truncated, _ = env.step(sequence[t, i])
                pending[i] = terminated or truncated
            np.testing.assert_array_equal(vobs[i], obs)
    assert starts >= n
    venv.close()


def test_a_pickled_env_keeps_its_integral():
    env = gym.make_vec("quadenv/Hover-v0", num_envs=3, error_integral=1.0, action_history=2)
    env.reset(seed=0)
    for action in actions(steps=6):
        env.step(np.tile(action, (3, 1)))
    copy = pickle.loads(pickle.dumps(env.unwrapped))
    action = np.tile(actions(seed=9, steps=1)[0], (3, 1))
    np.testing.assert_array_equal(env.step(action)[0], copy.step(action)[0])


@pytest.mark.parametrize("bad", [-0.1, MAX_ERROR_INTEGRAL + 1, float("nan"), True, "1", None])
def test_a_bad_bound_is_refused_naming_the_argument(bad):
    with pytest.raises(ValueError, match="error_integral"):
        gym.make("quadenv/Hover-v0", error_integral=bad)
    with pytest.raises(ValueError, match="error_integral"):
        gym.make_vec("quadenv/Hover-v0", num_envs=2, error_integral=bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), True, "0.1"])
def test_a_bad_radius_is_refused_naming_the_argument(bad):
    with pytest.raises(ValueError, match="error_integral_radius"):
        gym.make("quadenv/Hover-v0", error_integral=0.5, error_integral_radius=bad)
    with pytest.raises(ValueError, match=r"error_integral_radius .* needs error_integral"):
        gym.make("quadenv/Hover-v0", error_integral_radius=0.1)


def test_a_task_without_a_goal_error_is_refused():
    class Unscored(HoverTask):
        evaluation = None

    with pytest.raises(ValueError, match=r"error_integral .* declares no evaluation"):
        Unscored().observation_entries(0, "state", 0.5)
    assert "error_integral" not in Unscored().observation_layout(0, "state", 0.0)


def _settle(policy_cls, steps=1500, **kwargs):
    """The distance [m] to the target after ``steps`` of ``policy_cls`` from a start at rest
    0.3 m off it, in a steady wind that the controller does not model."""
    env = gym.make(
        "quadenv/Hover-v0",
        max_episode_steps=steps,
        disturbances={"wind_velocity": (1.5, -1.0, 0.0)},
        **kwargs,
    )
    policy = policy_cls(env)
    start = np.zeros(12)
    start[:3] = (0.3, -0.2, 1.1)
    obs, _ = env.reset(seed=0, options={"state": start})
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert not terminated
    env.close()
    return float(np.linalg.norm(info["state"][:3] - np.array(HoverTask().target)))


@pytest.mark.parametrize("cls_name", ["LQRPolicy", "MPCPolicy"])
def test_integral_action_removes_the_offset_of_a_steady_wind(cls_name):
    # a fact of linear control: a proportional-derivative law holds a steady force off the target
    # by force / stiffness; an integral of the error drives the offset to zero
    pytest.importorskip("scipy")
    if cls_name == "MPCPolicy":
        pytest.importorskip("osqp")
    from quadenv import baselines

    cls = getattr(baselines, cls_name)
    offset = _settle(cls)
    assert offset > 0.01, offset  # the wind's 0.45 N against the position weight
    assert _settle(cls, error_integral=1.0) < 1e-3 * offset


def test_the_integral_gain_is_checked():
    pytest.importorskip("scipy")
    from quadenv.baselines import LQRPolicy

    plain = gym.make("quadenv/Hover-v0")
    with pytest.raises(ValueError, match=r"integral_gain needs .* error_integral"):
        LQRPolicy(plain, integral_gain=0.5)
    integral = gym.make("quadenv/Hover-v0", error_integral=0.5)
    assert LQRPolicy(integral).integral_gain == 0.5 and LQRPolicy(plain).integral_gain == 0.0
    assert LQRPolicy(integral, integral_gain=0.0).integral_gain == 0.0
    for bad in (-1.0, float("inf"), True, "0.5"):
        with pytest.raises(ValueError, match="integral_gain"):
            LQRPolicy(integral, integral_gain=bad)


def test_the_integral_baselines_observe_the_integral_on_hover_only():
    from quadenv.train.policies import BASELINES, INTEGRAL_INTERFACE, resolve

    for name in ("lqr_integral", "mpc_integral"):
        assert name in BASELINES
        source = resolve(name)
        assert source.env_kwargs == INTEGRAL_INTERFACE
        assert source.applies_to("quadenv/Hover-v0")
        # the integral of a goal that switches (Checkpoint) or moves (Track) is not a steady offset
        assert not source.applies_to("quadenv/Checkpoint-v0")
        assert not source.applies_to("quadenv/Track-v0")
    assert resolve("lqr").env_kwargs == {}
