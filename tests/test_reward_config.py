"""Reward terms and reward configuration: what a partial ``reward={...}`` does, and the shaping
terms' definitions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import quadenv  # noqa: F401
from quadenv.tasks import CheckpointTask, HoverTask, RewardWeights


@pytest.mark.parametrize(("env_id", "task"), [("quadenv/Hover-v0", HoverTask),
                                              ("quadenv/Checkpoint-v0", CheckpointTask)])  # fmt: skip
def test_partial_reward_overrides_only_the_weights_it_names(env_id, task):
    defaults = task().reward
    env = gym.make(env_id, reward={"position": 2.0})
    weights = env.unwrapped.task.reward
    assert weights.position == 2.0
    for name in ("alive", "crash", "attitude", "rates", "effort", "progress", "reach"):
        assert getattr(weights, name) == getattr(defaults, name), name


def test_partial_nested_settings_keep_the_task_defaults():
    start = CheckpointTask.from_dict({"start": {"position": 0.3}}).start
    assert start.position == 0.3
    assert start.angle_deg == CheckpointTask().start.angle_deg == 5.0  # not the class default 10
    with pytest.raises(ValueError, match=r"unknown hover task.reward key\(s\) \['positon'\]"):
        HoverTask.from_dict({"reward": {"positon": 1.0}})


def test_a_full_reward_weights_instance_is_taken_as_it_is():
    weights = RewardWeights(proximity=1.0)
    assert HoverTask(reward=weights).reward.alive == 0.0


def test_shaping_terms_follow_their_definitions():
    scale = 0.5
    env = gym.make("quadenv/Hover-v0", reward={"alive": 0.0, "position": 0.0, "attitude": 0.0,
                   "rates": 0.0, "effort": 0.0, "proximity": 2.0, "velocity": 0.3,
                   "proximity_scale": scale})  # fmt: skip
    target = np.array(env.unwrapped.task.target)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, reward, terminated, _, info = env.step(rng.uniform(-0.3, 0.3, 4).astype(np.float32))
        s = info["state"]
        d = np.linalg.norm(target - s[0:3])
        terms = info["reward_terms"]
        assert terms["proximity"] == pytest.approx(2.0 / (1.0 + (d / scale) ** 2), rel=1e-12)
        assert terms["velocity"] == pytest.approx(-0.3 * np.linalg.norm(s[6:9]), rel=1e-12)
        assert reward == pytest.approx(sum(terms.values()), rel=1e-12)
        assert not terminated


def test_proximity_scale_is_checked():
    for bad in (0.0, 1e-200):
        with pytest.raises(ValueError, match=r"reward\.proximity_scale must be >= 0\.001"):
            RewardWeights(proximity_scale=bad)


def test_approach_is_the_change_of_proximity_and_telescopes():
    scale = 0.4
    env = gym.make("quadenv/Checkpoint-v0", reward={"approach": 3.0, "proximity_scale": scale})
    _, info = env.reset(seed=5)
    course = env.unwrapped._batch.goals[0]

    def proximity(state, g):
        return 1.0 / (1.0 + (np.linalg.norm(course[g] - state[0:3]) / scale) ** 2)

    state, goal, total = info["state"], 0, 0.0
    start = proximity(state, 0)
    for _ in range(60):  # towards the first checkpoint without reaching it
        _, _, terminated, _, info = env.step(np.array([0.0, 0.0, 0.05, 0.0], dtype=np.float32))
        assert info["checkpoint_index"] == goal and not terminated
        expected = 3.0 * (proximity(info["state"], goal) - proximity(state, goal))
        assert info["reward_terms"]["approach"] == pytest.approx(expected, abs=1e-12)
        total += info["reward_terms"]["approach"]
        state = info["state"]
    # a potential-based term: its sum is the potential's change over the episode
    assert total == pytest.approx(3.0 * (proximity(state, 0) - start), abs=1e-9)
